<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription
  fmiVersion="3.0"
  modelName="TriRotorAttitude"
  instantiationToken="{d522ec3b-47d6-48dc-b413-c16f01d79cd1}"
  description="Attitude dynamics of a tri-rotor UAV (Kali et al., SMC with time delay estimation, eqs. (1)-(5), (8)): ZYX Euler angles, rotor-thrust torques, external torques and the uncertain term h(t)."
  version="1.0"
  generationTool="hand-written C (fmu_src/), trirotor 0.2.0"
  variableNamingConvention="flat">

  <ModelExchange
    modelIdentifier="TriRotorAttitude"
    needsExecutionTool="false"
    canBeInstantiatedOnlyOncePerProcess="false"
    canGetAndSetFMUState="true"
    canSerializeFMUState="true"
    providesDirectionalDerivatives="true"
    providesAdjointDerivatives="true"
    providesPerElementDependencies="false"
    needsCompletedIntegratorStep="false"
    providesEvaluateDiscreteStates="false"/>

  <CoSimulation
    modelIdentifier="TriRotorAttitude"
    needsExecutionTool="false"
    canBeInstantiatedOnlyOncePerProcess="false"
    canGetAndSetFMUState="true"
    canSerializeFMUState="true"
    providesDirectionalDerivatives="true"
    providesAdjointDerivatives="true"
    providesPerElementDependencies="false"
    canHandleVariableCommunicationStepSize="true"
    maxOutputDerivativeOrder="0"
    providesIntermediateUpdate="false"
    mightReturnEarlyFromDoStep="true"
    canReturnEarlyAfterIntermediateUpdate="false"
    hasEventMode="true"
    providesEvaluateDiscreteStates="false"/>

  <UnitDefinitions>
    <Unit name="rad">
      <BaseUnit rad="1"/>
      <DisplayUnit name="deg" factor="57.29577951308232"/>
    </Unit>
    <Unit name="rad/s">
      <BaseUnit s="-1" rad="1"/>
      <DisplayUnit name="deg/s" factor="57.29577951308232"/>
    </Unit>
    <Unit name="rad/s2">
      <BaseUnit s="-2" rad="1"/>
    </Unit>
    <Unit name="N/s">
      <BaseUnit kg="1" m="1" s="-3"/>
    </Unit>
    <Unit name="N">
      <BaseUnit kg="1" m="1" s="-2"/>
    </Unit>
    <Unit name="N.m">
      <BaseUnit kg="1" m="2" s="-2"/>
    </Unit>
    <Unit name="kg.m2">
      <BaseUnit kg="1" m="2"/>
    </Unit>
    <Unit name="m">
      <BaseUnit m="1"/>
    </Unit>
    <Unit name="s">
      <BaseUnit s="1"/>
    </Unit>
  </UnitDefinitions>

  <LogCategories>
    <Category name="logEvents" description="Mode changes: instantiation, initialization, event and continuous-time mode, termination, reset"/>
    <Category name="logStatusWarning" description="Calls that returned fmi3Warning"/>
    <Category name="logStatusDiscard" description="Calls that returned fmi3Discard: a Co-Simulation step that ended at the pitch limit, a status the importer did not allow an early return"/>
    <Category name="logStatusError" description="Calls that returned fmi3Error (always logged)"/>
    <Category name="logStatusFatal" description="Calls that returned fmi3Fatal (not used by this model)"/>
    <Category name="logAll" description="All of the above"/>
  </LogCategories>

  <DefaultExperiment startTime="0" stopTime="5" tolerance="1e-8" stepSize="0.003"/>

  <!-- ModelVariables, in this order: the continuous states (x1 = Euler angles, x2 = their rates), their
       derivatives, the inputs, the calculated outputs, the fixed parameters (Table I, plus the singularity
       guard), the Co-Simulation's numerical parameter, the independent variable, the actuator limits and
       lags (ideal defaults: no limit, no lag), the applied thrusts and tilt, the actuator states 7..10
       (initial: the clipped commands) and their derivatives. No comments inside <ModelVariables>:
       OMSimulator 3.0's reader stops at them. -->
  <ModelVariables>
    <Float64 name="phi" valueReference="0" causality="output" variability="continuous" initial="exact" description="Roll angle phi (ZYX Euler angle, state x1[1])" unit="rad" displayUnit="deg" start="0"/>
    <Float64 name="theta" valueReference="1" causality="output" variability="continuous" initial="exact" description="Pitch angle theta (ZYX Euler angle, state x1[2]); |theta| must stay below pitch_limit" unit="rad" displayUnit="deg" start="0"/>
    <Float64 name="psi" valueReference="2" causality="output" variability="continuous" initial="exact" description="Yaw angle psi (ZYX Euler angle, state x1[3])" unit="rad" displayUnit="deg" start="0"/>
    <Float64 name="phi_dot" valueReference="3" causality="output" variability="continuous" initial="exact" description="Roll rate d(phi)/dt (state x2[1])" unit="rad/s" displayUnit="deg/s" start="0"/>
    <Float64 name="theta_dot" valueReference="4" causality="output" variability="continuous" initial="exact" description="Pitch rate d(theta)/dt (state x2[2])" unit="rad/s" displayUnit="deg/s" start="0"/>
    <Float64 name="psi_dot" valueReference="5" causality="output" variability="continuous" initial="exact" description="Yaw rate d(psi)/dt (state x2[3])" unit="rad/s" displayUnit="deg/s" start="0"/>

    <Float64 name="der(phi)" valueReference="6" causality="local" variability="continuous" description="Derivative of phi (= phi_dot)" unit="rad/s" derivative="0"/>
    <Float64 name="der(theta)" valueReference="7" causality="local" variability="continuous" description="Derivative of theta (= theta_dot)" unit="rad/s" derivative="1"/>
    <Float64 name="der(psi)" valueReference="8" causality="local" variability="continuous" description="Derivative of psi (= psi_dot)" unit="rad/s" derivative="2"/>
    <Float64 name="der(phi_dot)" valueReference="9" causality="local" variability="continuous" description="Roll acceleration, eq. (1) solved for Theta'' plus h_phi" unit="rad/s2" derivative="3"/>
    <Float64 name="der(theta_dot)" valueReference="10" causality="local" variability="continuous" description="Pitch acceleration, eq. (1) solved for Theta'' plus h_theta" unit="rad/s2" derivative="4"/>
    <Float64 name="der(psi_dot)" valueReference="11" causality="local" variability="continuous" description="Yaw acceleration, eq. (1) solved for Theta'' plus h_psi" unit="rad/s2" derivative="5"/>

    <Float64 name="f1" valueReference="12" causality="input" variability="continuous" description="Thrust of front rotor 1" unit="N" start="0"/>
    <Float64 name="f2" valueReference="13" causality="input" variability="continuous" description="Thrust of front rotor 2" unit="N" start="0"/>
    <Float64 name="f3" valueReference="14" causality="input" variability="continuous" description="Thrust of the tilting tail rotor 3" unit="N" start="0"/>
    <Float64 name="alpha" valueReference="15" causality="input" variability="continuous" description="Tilt angle of the tail rotor (eqs. (4), (5)); Table I gives none, pi/6 is our default" unit="rad" displayUnit="deg" start="0.52359877559829882"/>
    <Float64 name="tau_d_phi" valueReference="16" causality="input" variability="continuous" description="External disturbance torque about the body x axis, added to tau_phi" unit="N.m" start="0"/>
    <Float64 name="tau_d_theta" valueReference="17" causality="input" variability="continuous" description="External disturbance torque about the body y axis, added to tau_theta" unit="N.m" start="0"/>
    <Float64 name="tau_d_psi" valueReference="18" causality="input" variability="continuous" description="External disturbance torque about the body z axis, added to tau_psi" unit="N.m" start="0"/>
    <Float64 name="h_phi" valueReference="19" causality="input" variability="continuous" description="Uncertain term h(t) of eq. (8), added to d(phi_dot)/dt" unit="rad/s2" start="0"/>
    <Float64 name="h_theta" valueReference="20" causality="input" variability="continuous" description="Uncertain term h(t) of eq. (8), added to d(theta_dot)/dt" unit="rad/s2" start="0"/>
    <Float64 name="h_psi" valueReference="21" causality="input" variability="continuous" description="Uncertain term h(t) of eq. (8), added to d(psi_dot)/dt" unit="rad/s2" start="0"/>

    <Float64 name="tau_phi" valueReference="22" causality="output" variability="continuous" initial="calculated" description="Roll torque from the rotor thrusts, eq. (3): l2 (f1 - f2)" unit="N.m"/>
    <Float64 name="tau_theta" valueReference="23" causality="output" variability="continuous" initial="calculated" description="Pitch torque from the rotor thrusts, eq. (4): -l1 (f1 + f2) + l3 f3 cos(alpha)" unit="N.m"/>
    <Float64 name="tau_psi" valueReference="24" causality="output" variability="continuous" initial="calculated" description="Yaw torque from the rotor thrusts, eq. (5): -l3 f3 sin(alpha)" unit="N.m"/>
    <Float64 name="p" valueReference="25" causality="output" variability="continuous" initial="calculated" description="Body rate about x: first component of W Theta'" unit="rad/s" displayUnit="deg/s"/>
    <Float64 name="q" valueReference="26" causality="output" variability="continuous" initial="calculated" description="Body rate about y: second component of W Theta'" unit="rad/s" displayUnit="deg/s"/>
    <Float64 name="r" valueReference="27" causality="output" variability="continuous" initial="calculated" description="Body rate about z: third component of W Theta'" unit="rad/s" displayUnit="deg/s"/>

    <Float64 name="Ix" valueReference="28" causality="parameter" variability="fixed" initial="exact" description="Moment of inertia about the body x axis (Table I); must be &gt; 0" unit="kg.m2" min="1e-12" start="0.111132"/>
    <Float64 name="Iy" valueReference="29" causality="parameter" variability="fixed" initial="exact" description="Moment of inertia about the body y axis (Table I); must be &gt; 0" unit="kg.m2" min="1e-12" start="0.13282"/>
    <Float64 name="Iz" valueReference="30" causality="parameter" variability="fixed" initial="exact" description="Moment of inertia about the body z axis (Table I); must be &gt; 0" unit="kg.m2" min="1e-12" start="0.249039"/>
    <Float64 name="l1" valueReference="31" causality="parameter" variability="fixed" initial="exact" description="Arm length l1 of the front rotors in eq. (4) (Table I, Fig. 2); must be &gt; 0" unit="m" min="1e-12" start="0.275"/>
    <Float64 name="l2" valueReference="32" causality="parameter" variability="fixed" initial="exact" description="Arm length l2 of the front rotors in eq. (3) (Table I, Fig. 2); must be &gt; 0" unit="m" min="1e-12" start="0.42"/>
    <Float64 name="l3" valueReference="33" causality="parameter" variability="fixed" initial="exact" description="Arm length l3 of the tail rotor in eqs. (4), (5) (Table I, Fig. 2); must be &gt; 0" unit="m" min="1e-12" start="0.52"/>
    <Float64 name="pitch_limit" valueReference="34" causality="parameter" variability="fixed" initial="exact" description="Euler singularity guard: derivative evaluation with |theta| &gt;= pitch_limit returns fmi3Error (Model Exchange), a Co-Simulation step ends there; 0 &lt; pitch_limit &lt; pi/2 (default 89 deg)" unit="rad" displayUnit="deg" min="1e-6" max="1.5707963" start="1.5533430342749532"/>

    <Float64 name="cs_max_step" valueReference="35" causality="parameter" variability="fixed" initial="exact" description="Co-Simulation: longest internal RK4 substep; a communication step h is divided into ceil(h / cs_max_step) equal substeps; must be &gt; 0 (no effect in Model Exchange)" unit="s" min="1e-12" start="0.005"/>

    <Float64 name="time" valueReference="36" causality="independent" variability="continuous" description="Simulation time" unit="s"/>

    <Float64 name="f_min" valueReference="37" causality="parameter" variability="fixed" initial="exact" description="Lower limit of every rotor's thrust: a command below it is clipped; -INF (default): no limit. Must not be above f_max" unit="N" start="-INF"/>
    <Float64 name="f_max" valueReference="38" causality="parameter" variability="fixed" initial="exact" description="Upper limit of every rotor's thrust: a command above it is clipped; INF (default): no limit" unit="N" start="INF"/>
    <Float64 name="tau_motor" valueReference="39" causality="parameter" variability="fixed" initial="exact" description="First-order motor lag of every rotor: f_i_motor' = (clamp(f_i, f_min, f_max) - f_i_motor) / tau_motor; 0 (default): none, the applied thrust is the clipped command" unit="s" min="0" start="0"/>
    <Float64 name="alpha_min" valueReference="40" causality="parameter" variability="fixed" initial="exact" description="Lower limit of the tail-servo tilt: a command below it is clipped; -INF (default): no limit. Must not be above alpha_max" unit="rad" start="-INF"/>
    <Float64 name="alpha_max" valueReference="41" causality="parameter" variability="fixed" initial="exact" description="Upper limit of the tail-servo tilt: a command above it is clipped; INF (default): no limit" unit="rad" start="INF"/>
    <Float64 name="alpha_rate_max" valueReference="42" causality="parameter" variability="fixed" initial="exact" description="Rate limit of the tail servo, |alpha_servo'| &lt;= alpha_rate_max; INF (default): none. A finite value needs tau_servo &gt; 0" unit="rad/s" start="INF"/>
    <Float64 name="tau_servo" valueReference="43" causality="parameter" variability="fixed" initial="exact" description="First-order lag of the tail servo: alpha_servo' = clamp((clamp(alpha, alpha_min, alpha_max) - alpha_servo) / tau_servo, -alpha_rate_max, alpha_rate_max); 0 (default): none, the applied tilt is the clipped command" unit="s" min="0" start="0"/>

    <Float64 name="f1_applied" valueReference="44" causality="output" variability="continuous" initial="calculated" description="Thrust rotor 1 applies: f1_motor with a motor lag, else f1 clipped to [f_min, f_max] (= f1 by default)" unit="N"/>
    <Float64 name="f2_applied" valueReference="45" causality="output" variability="continuous" initial="calculated" description="Thrust rotor 2 applies: f2_motor with a motor lag, else f2 clipped to [f_min, f_max] (= f2 by default)" unit="N"/>
    <Float64 name="f3_applied" valueReference="46" causality="output" variability="continuous" initial="calculated" description="Thrust rotor 3 applies: f3_motor with a motor lag, else f3 clipped to [f_min, f_max] (= f3 by default)" unit="N"/>
    <Float64 name="alpha_applied" valueReference="47" causality="output" variability="continuous" initial="calculated" description="Tilt the tail servo applies: alpha_servo with a servo lag, else alpha clipped to [alpha_min, alpha_max] (= alpha by default)" unit="rad" displayUnit="deg"/>

    <Float64 name="f1_motor" valueReference="48" causality="local" variability="continuous" initial="calculated" description="Motor-lag state of rotor 1 (state 7); starts at the clipped command; inert (derivative 0) when tau_motor = 0" unit="N"/>
    <Float64 name="f2_motor" valueReference="49" causality="local" variability="continuous" initial="calculated" description="Motor-lag state of rotor 2 (state 8); starts at the clipped command; inert (derivative 0) when tau_motor = 0" unit="N"/>
    <Float64 name="f3_motor" valueReference="50" causality="local" variability="continuous" initial="calculated" description="Motor-lag state of rotor 3 (state 9); starts at the clipped command; inert (derivative 0) when tau_motor = 0" unit="N"/>
    <Float64 name="alpha_servo" valueReference="51" causality="local" variability="continuous" initial="calculated" description="Tail-servo state (state 10); starts at the clipped command; inert (derivative 0) when tau_servo = 0" unit="rad" displayUnit="deg"/>
    <Float64 name="der(f1_motor)" valueReference="52" causality="local" variability="continuous" description="Derivative of f1_motor" unit="N/s" derivative="48"/>
    <Float64 name="der(f2_motor)" valueReference="53" causality="local" variability="continuous" description="Derivative of f2_motor" unit="N/s" derivative="49"/>
    <Float64 name="der(f3_motor)" valueReference="54" causality="local" variability="continuous" description="Derivative of f3_motor" unit="N/s" derivative="50"/>
    <Float64 name="der(alpha_servo)" valueReference="55" causality="local" variability="continuous" description="Derivative of alpha_servo" unit="rad/s" derivative="51"/>
    <Float64 name="phi_0" valueReference="56" causality="parameter" variability="fixed" initial="exact" description="Initial roll angle [the start value of phi under a parameter's name, for importers that set parameters only]: phi starts at this value; setting phi's start value or phi_0 before initialization sets both (the later wins)" unit="rad" displayUnit="deg" start="0"/>
    <Float64 name="theta_0" valueReference="57" causality="parameter" variability="fixed" initial="exact" description="Initial pitch angle [the start value of theta under a parameter's name, for importers that set parameters only]: theta starts at this value; setting theta's start value or theta_0 before initialization sets both (the later wins)" unit="rad" displayUnit="deg" start="0"/>
    <Float64 name="psi_0" valueReference="58" causality="parameter" variability="fixed" initial="exact" description="Initial yaw angle [the start value of psi under a parameter's name, for importers that set parameters only]: psi starts at this value; setting psi's start value or psi_0 before initialization sets both (the later wins)" unit="rad" displayUnit="deg" start="0"/>
    <Float64 name="phi_dot_0" valueReference="59" causality="parameter" variability="fixed" initial="exact" description="Initial roll rate [the start value of phi_dot under a parameter's name, for importers that set parameters only]: phi_dot starts at this value; setting phi_dot's start value or phi_dot_0 before initialization sets both (the later wins)" unit="rad/s" displayUnit="deg/s" start="0"/>
    <Float64 name="theta_dot_0" valueReference="60" causality="parameter" variability="fixed" initial="exact" description="Initial pitch rate [the start value of theta_dot under a parameter's name, for importers that set parameters only]: theta_dot starts at this value; setting theta_dot's start value or theta_dot_0 before initialization sets both (the later wins)" unit="rad/s" displayUnit="deg/s" start="0"/>
    <Float64 name="psi_dot_0" valueReference="61" causality="parameter" variability="fixed" initial="exact" description="Initial yaw rate [the start value of psi_dot under a parameter's name, for importers that set parameters only]: psi_dot starts at this value; setting psi_dot's start value or psi_dot_0 before initialization sets both (the later wins)" unit="rad/s" displayUnit="deg/s" start="0"/>
  </ModelVariables>

  <ModelStructure>
    <Output valueReference="0" dependencies="0"/>
    <Output valueReference="1" dependencies="1"/>
    <Output valueReference="2" dependencies="2"/>
    <Output valueReference="3" dependencies="3"/>
    <Output valueReference="4" dependencies="4"/>
    <Output valueReference="5" dependencies="5"/>
    <Output valueReference="22" dependencies="12 13 48 49"/>
    <Output valueReference="23" dependencies="12 13 14 15 48 49 50 51"/>
    <Output valueReference="24" dependencies="14 15 50 51"/>
    <Output valueReference="25" dependencies="1 3 5"/>
    <Output valueReference="26" dependencies="0 1 4 5"/>
    <Output valueReference="27" dependencies="0 1 4 5"/>
    <Output valueReference="44" dependencies="12 48"/>
    <Output valueReference="45" dependencies="13 49"/>
    <Output valueReference="46" dependencies="14 50"/>
    <Output valueReference="47" dependencies="15 51"/>
    <ContinuousStateDerivative valueReference="6" dependencies="3"/>
    <ContinuousStateDerivative valueReference="7" dependencies="4"/>
    <ContinuousStateDerivative valueReference="8" dependencies="5"/>
    <ContinuousStateDerivative valueReference="9" dependencies="0 1 3 4 5 12 13 14 15 16 17 18 19 48 49 50 51"/>
    <ContinuousStateDerivative valueReference="10" dependencies="0 1 3 4 5 12 13 14 15 17 18 20 48 49 50 51"/>
    <ContinuousStateDerivative valueReference="11" dependencies="0 1 3 4 5 12 13 14 15 17 18 21 48 49 50 51"/>
    <ContinuousStateDerivative valueReference="52" dependencies="12 48"/>
    <ContinuousStateDerivative valueReference="53" dependencies="13 49"/>
    <ContinuousStateDerivative valueReference="54" dependencies="14 50"/>
    <ContinuousStateDerivative valueReference="55" dependencies="15 51"/>
    <InitialUnknown valueReference="6" dependencies="3 59"/>
    <InitialUnknown valueReference="7" dependencies="4 60"/>
    <InitialUnknown valueReference="8" dependencies="5 61"/>
    <InitialUnknown valueReference="9" dependencies="0 1 3 4 5 12 13 14 15 16 17 18 19 28 29 30 31 32 33 34 37 38 40 41 56 57 59 60 61"/>
    <InitialUnknown valueReference="10" dependencies="0 1 3 4 5 12 13 14 15 17 18 20 28 29 30 31 33 34 37 38 40 41 56 57 59 60 61"/>
    <InitialUnknown valueReference="11" dependencies="0 1 3 4 5 12 13 14 15 17 18 21 28 29 30 31 33 34 37 38 40 41 56 57 59 60 61"/>
    <InitialUnknown valueReference="22" dependencies="12 13 32 37 38"/>
    <InitialUnknown valueReference="23" dependencies="12 13 14 15 31 33 37 38 40 41"/>
    <InitialUnknown valueReference="24" dependencies="14 15 33 37 38 40 41"/>
    <InitialUnknown valueReference="25" dependencies="1 3 5 57 59 61"/>
    <InitialUnknown valueReference="26" dependencies="0 1 4 5 56 57 60 61"/>
    <InitialUnknown valueReference="27" dependencies="0 1 4 5 56 57 60 61"/>
    <InitialUnknown valueReference="44" dependencies="12 37 38"/>
    <InitialUnknown valueReference="45" dependencies="13 37 38"/>
    <InitialUnknown valueReference="46" dependencies="14 37 38"/>
    <InitialUnknown valueReference="47" dependencies="15 40 41"/>
    <InitialUnknown valueReference="48" dependencies="12 37 38"/>
    <InitialUnknown valueReference="49" dependencies="13 37 38"/>
    <InitialUnknown valueReference="50" dependencies="14 37 38"/>
    <InitialUnknown valueReference="51" dependencies="15 40 41"/>
    <InitialUnknown valueReference="52" dependencies=""/>
    <InitialUnknown valueReference="53" dependencies=""/>
    <InitialUnknown valueReference="54" dependencies=""/>
    <InitialUnknown valueReference="55" dependencies=""/>
  </ModelStructure>

</fmiModelDescription>
