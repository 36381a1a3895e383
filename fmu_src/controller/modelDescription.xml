<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription
  fmiVersion="2.0"
  modelName="SmcTdeController"
  guid="{06b6c02e-3eed-4ede-b56c-b2ed7b8f698e}"
  description="Sliding-mode attitude controller with time-delay estimation (SMC+TDE) of a tri-rotor UAV, Kali et al. section III, eqs. (9)-(15): a sampled controller, one fmi2DoStep per sample Ts; the C law of trirotor_control (controller/c/smc_tde.c)."
  version="0.2.0"
  generationTool="hand-written C (fmu_src/controller/), trirotor 0.2.0"
  variableNamingConvention="flat"
  numberOfEventIndicators="0">

  <CoSimulation
    modelIdentifier="SmcTdeController"
    needsExecutionTool="false"
    canHandleVariableCommunicationStepSize="false"
    canInterpolateInputs="false"
    maxOutputDerivativeOrder="0"
    canRunAsynchronuously="false"
    canBeInstantiatedOnlyOncePerProcess="false"
    canNotUseMemoryManagementFunctions="true"
    canGetAndSetFMUstate="false"
    canSerializeFMUstate="false"
    providesDirectionalDerivative="false">
    <SourceFiles>
      <File name="law.c"/>
      <File name="trig.c"/>
      <File name="controller.c"/>
      <File name="instance.c"/>
      <File name="fmi2_wrapper.c"/>
    </SourceFiles>
  </CoSimulation>

  <UnitDefinitions>
    <Unit name="rad">
      <BaseUnit rad="1"/>
    </Unit>
    <Unit name="rad/s">
      <BaseUnit s="-1" rad="1"/>
    </Unit>
    <Unit name="rad/s2">
      <BaseUnit s="-2" rad="1"/>
    </Unit>
    <Unit name="1/s">
      <BaseUnit s="-1"/>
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

  <TypeDefinitions>
    <SimpleType name="SwitchingFunction">
      <Enumeration>
        <Item name="sign" value="1" description="sign(S), sign(0) = 0: eq. (14)"/>
        <Item name="sat" value="2" description="sat(S / phi_b): boundary layer of width phi_b"/>
        <Item name="tanh" value="3" description="tanh(S / phi_b)"/>
      </Enumeration>
    </SimpleType>
  </TypeDefinitions>

  <LogCategories>
    <Category name="logEvents" description="Mode changes: instantiation, initialization, termination, reset"/>
    <Category name="logStatusWarning" description="Calls that returned fmi2Warning"/>
    <Category name="logStatusDiscard" description="Calls that returned fmi2Discard (a status fmi2Get*Status cannot give)"/>
    <Category name="logStatusError" description="Calls that returned fmi2Error (always logged)"/>
    <Category name="logStatusFatal" description="Calls that returned fmi2Fatal (not used)"/>
    <Category name="logAll" description="All of the above"/>
  </LogCategories>

  <DefaultExperiment startTime="0" stopTime="10" stepSize="0.003"/>

  <ModelVariables>
    <!-- 1 -->
    <ScalarVariable name="phi" valueReference="0" description="measured Euler angle phi (the plant's output phi)" causality="input" variability="continuous">
      <Real unit="rad" start="0"/>
    </ScalarVariable>
    <!-- 2 -->
    <ScalarVariable name="theta" valueReference="1" description="measured Euler angle theta (the plant's output theta)" causality="input" variability="continuous">
      <Real unit="rad" start="0"/>
    </ScalarVariable>
    <!-- 3 -->
    <ScalarVariable name="psi" valueReference="2" description="measured Euler angle psi (the plant's output psi)" causality="input" variability="continuous">
      <Real unit="rad" start="0"/>
    </ScalarVariable>
    <!-- 4 -->
    <ScalarVariable name="phi_dot" valueReference="3" description="measured Euler-angle rate d(phi)/dt, NOT a body rate (the plant's output phi_dot)" causality="input" variability="continuous">
      <Real unit="rad/s" start="0"/>
    </ScalarVariable>
    <!-- 5 -->
    <ScalarVariable name="theta_dot" valueReference="4" description="measured Euler-angle rate d(theta)/dt, NOT a body rate (the plant's output theta_dot)" causality="input" variability="continuous">
      <Real unit="rad/s" start="0"/>
    </ScalarVariable>
    <!-- 6 -->
    <ScalarVariable name="psi_dot" valueReference="5" description="measured Euler-angle rate d(psi)/dt, NOT a body rate (the plant's output psi_dot)" causality="input" variability="continuous">
      <Real unit="rad/s" start="0"/>
    </ScalarVariable>
    <!-- 7 -->
    <ScalarVariable name="phi_ref" valueReference="6" description="reference angle x1d for phi" causality="input" variability="continuous">
      <Real unit="rad" start="0"/>
    </ScalarVariable>
    <!-- 8 -->
    <ScalarVariable name="theta_ref" valueReference="7" description="reference angle x1d for theta" causality="input" variability="continuous">
      <Real unit="rad" start="0"/>
    </ScalarVariable>
    <!-- 9 -->
    <ScalarVariable name="psi_ref" valueReference="8" description="reference angle x1d for psi" causality="input" variability="continuous">
      <Real unit="rad" start="0"/>
    </ScalarVariable>
    <!-- 10 -->
    <ScalarVariable name="phi_dot_ref" valueReference="9" description="reference rate x2d for phi" causality="input" variability="continuous">
      <Real unit="rad/s" start="0"/>
    </ScalarVariable>
    <!-- 11 -->
    <ScalarVariable name="theta_dot_ref" valueReference="10" description="reference rate x2d for theta" causality="input" variability="continuous">
      <Real unit="rad/s" start="0"/>
    </ScalarVariable>
    <!-- 12 -->
    <ScalarVariable name="psi_dot_ref" valueReference="11" description="reference rate x2d for psi" causality="input" variability="continuous">
      <Real unit="rad/s" start="0"/>
    </ScalarVariable>
    <!-- 13 -->
    <ScalarVariable name="phi_ddot_ref" valueReference="12" description="reference acceleration x2d_dot for phi" causality="input" variability="continuous">
      <Real unit="rad/s2" start="0"/>
    </ScalarVariable>
    <!-- 14 -->
    <ScalarVariable name="theta_ddot_ref" valueReference="13" description="reference acceleration x2d_dot for theta" causality="input" variability="continuous">
      <Real unit="rad/s2" start="0"/>
    </ScalarVariable>
    <!-- 15 -->
    <ScalarVariable name="psi_ddot_ref" valueReference="14" description="reference acceleration x2d_dot for psi" causality="input" variability="continuous">
      <Real unit="rad/s2" start="0"/>
    </ScalarVariable>
    <!-- 16 -->
    <ScalarVariable name="tau_phi_applied" valueReference="15" description="torque on phi that really acted on [t_k, t_k+1) (e.g. after saturation); used by the TDE only when tau_applied_valid is true at DoStep" causality="input" variability="continuous">
      <Real unit="N.m" start="0"/>
    </ScalarVariable>
    <!-- 17 -->
    <ScalarVariable name="tau_theta_applied" valueReference="16" description="torque on theta that really acted on [t_k, t_k+1) (e.g. after saturation); used by the TDE only when tau_applied_valid is true at DoStep" causality="input" variability="continuous">
      <Real unit="N.m" start="0"/>
    </ScalarVariable>
    <!-- 18 -->
    <ScalarVariable name="tau_psi_applied" valueReference="17" description="torque on psi that really acted on [t_k, t_k+1) (e.g. after saturation); used by the TDE only when tau_applied_valid is true at DoStep" causality="input" variability="continuous">
      <Real unit="N.m" start="0"/>
    </ScalarVariable>
    <!-- 19 -->
    <ScalarVariable name="tau_phi" valueReference="18" description="commanded body torque on phi, eqs. (11)-(13), held on [t_k, t_k+1)" causality="output" variability="discrete" initial="calculated">
      <Real unit="N.m"/>
    </ScalarVariable>
    <!-- 20 -->
    <ScalarVariable name="tau_theta" valueReference="19" description="commanded body torque on theta, eqs. (11)-(13), held on [t_k, t_k+1)" causality="output" variability="discrete" initial="calculated">
      <Real unit="N.m"/>
    </ScalarVariable>
    <!-- 21 -->
    <ScalarVariable name="tau_psi" valueReference="20" description="commanded body torque on psi, eqs. (11)-(13), held on [t_k, t_k+1)" causality="output" variability="discrete" initial="calculated">
      <Real unit="N.m"/>
    </ScalarVariable>
    <!-- 22 -->
    <ScalarVariable name="f1" valueReference="21" description="thrust of front rotor 1 for the torque command, exact inverse of eq. (6) with the nominal l1, l2, l3, alpha (attitude part only, may be negative)" causality="output" variability="discrete" initial="calculated">
      <Real unit="N"/>
    </ScalarVariable>
    <!-- 23 -->
    <ScalarVariable name="f2" valueReference="22" description="thrust of front rotor 2 for the torque command, exact inverse of eq. (6) with the nominal l1, l2, l3, alpha (attitude part only, may be negative)" causality="output" variability="discrete" initial="calculated">
      <Real unit="N"/>
    </ScalarVariable>
    <!-- 24 -->
    <ScalarVariable name="f3" valueReference="23" description="thrust of tail rotor 3 for the torque command, exact inverse of eq. (6) with the nominal l1, l2, l3, alpha (attitude part only, may be negative)" causality="output" variability="discrete" initial="calculated">
      <Real unit="N"/>
    </ScalarVariable>
    <!-- 25 -->
    <ScalarVariable name="S_phi" valueReference="24" description="sliding variable S = e' + lam e of phi, eq. (9)" causality="output" variability="discrete" initial="calculated">
      <Real unit="rad/s"/>
    </ScalarVariable>
    <!-- 26 -->
    <ScalarVariable name="S_theta" valueReference="25" description="sliding variable S = e' + lam e of theta, eq. (9)" causality="output" variability="discrete" initial="calculated">
      <Real unit="rad/s"/>
    </ScalarVariable>
    <!-- 27 -->
    <ScalarVariable name="S_psi" valueReference="26" description="sliding variable S = e' + lam e of psi, eq. (9)" causality="output" variability="discrete" initial="calculated">
      <Real unit="rad/s"/>
    </ScalarVariable>
    <!-- 28 -->
    <ScalarVariable name="h_hat_phi" valueReference="27" description="TDE estimate of the lumped disturbance on phi, eq. (15) (0 for the first delay_samples samples and without TDE)" causality="output" variability="discrete" initial="calculated">
      <Real unit="rad/s2"/>
    </ScalarVariable>
    <!-- 29 -->
    <ScalarVariable name="h_hat_theta" valueReference="28" description="TDE estimate of the lumped disturbance on theta, eq. (15) (0 for the first delay_samples samples and without TDE)" causality="output" variability="discrete" initial="calculated">
      <Real unit="rad/s2"/>
    </ScalarVariable>
    <!-- 30 -->
    <ScalarVariable name="h_hat_psi" valueReference="29" description="TDE estimate of the lumped disturbance on psi, eq. (15) (0 for the first delay_samples samples and without TDE)" causality="output" variability="discrete" initial="calculated">
      <Real unit="rad/s2"/>
    </ScalarVariable>
    <!-- 31 -->
    <ScalarVariable name="lam_phi" valueReference="30" description="sliding-surface slope lambda of phi, eq. (9); &gt; 0" causality="parameter" variability="fixed">
      <Real unit="1/s" min="0" start="10"/>
    </ScalarVariable>
    <!-- 32 -->
    <ScalarVariable name="lam_theta" valueReference="31" description="sliding-surface slope lambda of theta, eq. (9); &gt; 0" causality="parameter" variability="fixed">
      <Real unit="1/s" min="0" start="10"/>
    </ScalarVariable>
    <!-- 33 -->
    <ScalarVariable name="lam_psi" valueReference="32" description="sliding-surface slope lambda of psi, eq. (9); &gt; 0" causality="parameter" variability="fixed">
      <Real unit="1/s" min="0" start="10"/>
    </ScalarVariable>
    <!-- 34 -->
    <ScalarVariable name="K_phi" valueReference="33" description="switching gain K of phi, eq. (13); &gt; 0" causality="parameter" variability="fixed">
      <Real unit="rad/s2" min="0" start="2"/>
    </ScalarVariable>
    <!-- 35 -->
    <ScalarVariable name="K_theta" valueReference="34" description="switching gain K of theta, eq. (13); &gt; 0" causality="parameter" variability="fixed">
      <Real unit="rad/s2" min="0" start="2"/>
    </ScalarVariable>
    <!-- 36 -->
    <ScalarVariable name="K_psi" valueReference="35" description="switching gain K of psi, eq. (13); &gt; 0" causality="parameter" variability="fixed">
      <Real unit="rad/s2" min="0" start="2"/>
    </ScalarVariable>
    <!-- 37 -->
    <ScalarVariable name="Ts" valueReference="36" description="sample period; every fmi2DoStep must advance by exactly Ts" causality="parameter" variability="fixed">
      <Real unit="s" min="0" start="0.003"/>
    </ScalarVariable>
    <!-- 38 -->
    <ScalarVariable name="Ix" valueReference="37" description="nominal principal inertia Ix of the control law (Table I); &gt; 0" causality="parameter" variability="fixed">
      <Real unit="kg.m2" min="0" start="0.111132"/>
    </ScalarVariable>
    <!-- 39 -->
    <ScalarVariable name="Iy" valueReference="38" description="nominal principal inertia Iy of the control law (Table I); &gt; 0" causality="parameter" variability="fixed">
      <Real unit="kg.m2" min="0" start="0.13282"/>
    </ScalarVariable>
    <!-- 40 -->
    <ScalarVariable name="Iz" valueReference="39" description="nominal principal inertia Iz of the control law (Table I); &gt; 0" causality="parameter" variability="fixed">
      <Real unit="kg.m2" min="0" start="0.249039"/>
    </ScalarVariable>
    <!-- 41 -->
    <ScalarVariable name="l1" valueReference="40" description="lever arm l1 of eq. (6), for the thrust outputs (Table I); &gt; 0" causality="parameter" variability="fixed">
      <Real unit="m" min="0" start="0.275"/>
    </ScalarVariable>
    <!-- 42 -->
    <ScalarVariable name="l2" valueReference="41" description="lever arm l2 of eq. (6), for the thrust outputs (Table I); &gt; 0" causality="parameter" variability="fixed">
      <Real unit="m" min="0" start="0.42"/>
    </ScalarVariable>
    <!-- 43 -->
    <ScalarVariable name="l3" valueReference="42" description="lever arm l3 of eq. (6), for the thrust outputs (Table I); &gt; 0" causality="parameter" variability="fixed">
      <Real unit="m" min="0" start="0.52"/>
    </ScalarVariable>
    <!-- 44 -->
    <ScalarVariable name="alpha" valueReference="43" description="tail-rotor tilt of eq. (6), for the thrust outputs; in (0, pi)" causality="parameter" variability="fixed">
      <Real unit="rad" min="0" max="3.1415926535897931" start="0.52359877559829882"/>
    </ScalarVariable>
    <!-- 45 -->
    <ScalarVariable name="phi_b" valueReference="44" description="boundary-layer width of sat/tanh switching; 0 = none (sign switching only)" causality="parameter" variability="fixed">
      <Real unit="rad/s" min="0" start="0"/>
    </ScalarVariable>
    <!-- 46 -->
    <ScalarVariable name="cos_theta_min" valueReference="45" description="smallest accepted |cos(theta)| (Euler singularity guard); in (0, 1)" causality="parameter" variability="fixed">
      <Real min="0" max="1" start="0.05"/>
    </ScalarVariable>
    <!-- 47 -->
    <ScalarVariable name="delay_samples" valueReference="46" description="TDE delay n in samples, L = n Ts; 1 .. 16" causality="parameter" variability="fixed">
      <Integer min="1" max="16" start="1"/>
    </ScalarVariable>
    <!-- 48 -->
    <ScalarVariable name="switching" valueReference="47" description="switching function sw of eqs. (13)-(14): 1 sign, 2 sat(S/phi_b), 3 tanh(S/phi_b)" causality="parameter" variability="fixed">
      <Enumeration declaredType="SwitchingFunction" start="1"/>
    </ScalarVariable>
    <!-- 49 -->
    <ScalarVariable name="use_tde" valueReference="48" description="time-delay estimation on (false: plain SMC, h_hat = 0)" causality="parameter" variability="fixed">
      <Boolean start="true"/>
    </ScalarVariable>
    <!-- 50 -->
    <ScalarVariable name="tau_applied_valid" valueReference="49" description="true: tau_*_applied hold the torque that acted after this sample, and DoStep reports it to the TDE" causality="input" variability="discrete">
      <Boolean start="false"/>
    </ScalarVariable>
    <!-- 51 -->
    <ScalarVariable name="switching_code" valueReference="51" description="switching as an Integer, for importers that set no Enumeration: 1 sign, 2 sat(S/phi_b), 3 tanh(S/phi_b); one value with switching (setting either sets both, the later wins)" causality="parameter" variability="fixed">
      <Integer min="1" max="3" start="1"/>
    </ScalarVariable>
  </ModelVariables>

  <ModelStructure>
    <Outputs>
      <Unknown index="19" dependencies="1 2 3 4 5 6 7 8 9 10 11 12 13 14 15"/>
      <Unknown index="20" dependencies="1 2 3 4 5 6 7 8 9 10 11 12 13 14 15"/>
      <Unknown index="21" dependencies="1 2 3 4 5 6 7 8 9 10 11 12 13 14 15"/>
      <Unknown index="22" dependencies="1 2 3 4 5 6 7 8 9 10 11 12 13 14 15"/>
      <Unknown index="23" dependencies="1 2 3 4 5 6 7 8 9 10 11 12 13 14 15"/>
      <Unknown index="24" dependencies="1 2 3 4 5 6 7 8 9 10 11 12 13 14 15"/>
      <Unknown index="25" dependencies="1 4 7 10"/>
      <Unknown index="26" dependencies="2 5 8 11"/>
      <Unknown index="27" dependencies="3 6 9 12"/>
      <Unknown index="28" dependencies="4 5 6"/>
      <Unknown index="29" dependencies="4 5 6"/>
      <Unknown index="30" dependencies="4 5 6"/>
    </Outputs>
    <InitialUnknowns>
      <Unknown index="19"/>
      <Unknown index="20"/>
      <Unknown index="21"/>
      <Unknown index="22"/>
      <Unknown index="23"/>
      <Unknown index="24"/>
      <Unknown index="25"/>
      <Unknown index="26"/>
      <Unknown index="27"/>
      <Unknown index="28"/>
      <Unknown index="29"/>
      <Unknown index="30"/>
    </InitialUnknowns>
  </ModelStructure>

</fmiModelDescription>
