<?xml version="1.0" encoding="utf-8"?>
<!-- Anti-roll tank example: the 1-DOF ship-roll FMU coupled to the warp_isph tank FMU.
     Built by run.py into build/: ShipRoll.fmu, tank.fmu and their *_OspModelDescription.xml
     (libcosim finds those beside each FMU, named after its modelName).
     Ship parameters: the design of README.md (tuned to the tank's first sloshing mode,
     5.366 rad/s; 5 % roll damping with the liquid frozen). run.py checks them against the
     tank case before it runs. Both models use SNAME axes (x forward, z down); the tank's
     moment reference point and pivot are on the roll axis, 0.1 m below the tank floor. -->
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
                <InitialValue variable="liquid_frozen"><Boolean value="false"/></InitialValue>
            </InitialValues>
        </Simulator>
        <Simulator name="tank" source="build/tank.fmu" stepSize="0.01">
            <InitialValues>
                <InitialValue variable="axes"><String value="sname"/></InitialValue>
                <InitialValue variable="include_static"><Boolean value="true"/></InitialValue>
            </InitialValues>
        </Simulator>
    </Simulators>
    <Connections>
        <VariableGroupConnection>
            <VariableGroup simulator="ship" name="ship_angular_displacement"/>
            <VariableGroup simulator="tank" name="tank_angular_displacement"/>
        </VariableGroupConnection>
        <VariableGroupConnection>
            <VariableGroup simulator="ship" name="ship_angular_velocity"/>
            <VariableGroup simulator="tank" name="tank_angular_velocity"/>
        </VariableGroupConnection>
        <VariableGroupConnection>
            <VariableGroup simulator="ship" name="ship_angular_acceleration"/>
            <VariableGroup simulator="tank" name="tank_angular_acceleration"/>
        </VariableGroupConnection>
        <VariableGroupConnection>
            <VariableGroup simulator="tank" name="liquid_moment"/>
            <VariableGroup simulator="ship" name="tank_moment"/>
        </VariableGroupConnection>
    </Connections>
</OspSystemStructure>
