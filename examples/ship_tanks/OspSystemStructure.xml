<?xml version="1.0" encoding="utf-8"?>
<!-- Ship with two tanks: the 1-DOF ship-roll FMU of examples/antiroll_tank coupled to one
     warp_isph ship FMU holding two anti-roll tank sections fore and aft (ship.toml).
     Built by run.py into build/: ShipRoll.fmu, ship.fmu and their *_OspModelDescription.xml.
     Ship parameters: those of antiroll_tank (tuned to the tank's first sloshing mode), with
     tank_length 0.25 m: the ship FMU's moment is the sum of two sections per metre, and two
     sections of 0.25 m are antiroll_tank's 0.5 m tank. SNAME axes in both models. -->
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
                <InitialValue variable="tank_length"><Real value="0.25"/></InitialValue>
                <InitialValue variable="liquid_frozen"><Boolean value="false"/></InitialValue>
            </InitialValues>
        </Simulator>
        <Simulator name="tanks" source="build/ship.fmu" stepSize="0.01">
            <InitialValues>
                <InitialValue variable="axes"><String value="sname"/></InitialValue>
                <InitialValue variable="include_static"><Boolean value="true"/></InitialValue>
            </InitialValues>
        </Simulator>
    </Simulators>
    <Connections>
        <VariableGroupConnection>
            <VariableGroup simulator="ship" name="ship_angular_displacement"/>
            <VariableGroup simulator="tanks" name="tank_angular_displacement"/>
        </VariableGroupConnection>
        <VariableGroupConnection>
            <VariableGroup simulator="ship" name="ship_angular_velocity"/>
            <VariableGroup simulator="tanks" name="tank_angular_velocity"/>
        </VariableGroupConnection>
        <VariableGroupConnection>
            <VariableGroup simulator="ship" name="ship_angular_acceleration"/>
            <VariableGroup simulator="tanks" name="tank_angular_acceleration"/>
        </VariableGroupConnection>
        <VariableGroupConnection>
            <VariableGroup simulator="tanks" name="liquid_moment"/>
            <VariableGroup simulator="ship" name="tank_moment"/>
        </VariableGroupConnection>
    </Connections>
</OspSystemStructure>
