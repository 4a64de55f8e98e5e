<?xml version="1.0" encoding="utf-8"?>
<!-- Anti-roll tank example, reference run: the same ship with the tank liquid frozen solid
     (its roll inertia about the roll axis and the heeling moment of its weight added to the
     ship; no tank FMU). Values: README.md, checked by run.py. -->
<OspSystemStructure xmlns="http://opensimulationplatform.com/MSMI/OSPSystemStructure" version="0.1">
    <StartTime>0.0</StartTime>
    <BaseStepSize>0.01</BaseStepSize>
    <Algorithm>fixedStep</Algorithm>
    <Simulators>
        <Simulator name="ship" source="build/ShipRoll.fmu" stepSize="0.01">
            <InitialValues>
                <InitialValue variable="inertia"><Real value="6.229"/></InitialValue>
                <InitialValue variable="damping"><Real value="3.499"/></InitialValue>
                <InitialValue variable="restoring"><Real value="200.0"/></InitialValue>
                <InitialValue variable="wave_amplitude"><Real value="1.502"/></InitialValue>
                <InitialValue variable="wave_period"><Real value="1.171"/></InitialValue>
                <InitialValue variable="wave_ramp"><Real value="3.0"/></InitialValue>
                <InitialValue variable="tank_length"><Real value="0.5"/></InitialValue>
                <InitialValue variable="liquid_frozen"><Boolean value="true"/></InitialValue>
                <InitialValue variable="frozen_inertia"><Real value="0.29167"/></InitialValue>
                <InitialValue variable="frozen_heeling"><Real value="12.2625"/></InitialValue>
            </InitialValues>
        </Simulator>
    </Simulators>
</OspSystemStructure>
