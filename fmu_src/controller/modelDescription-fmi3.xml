<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription
  fmiVersion="3.0"
  modelName="SmcTdeController"
  instantiationToken="{06b6c02e-3eed-4ede-b56c-b2ed7b8f698e}"
  description="Sliding-mode attitude controller with time-delay estimation (SMC+TDE) of a tri-rotor UAV, Kali et al. section III, eqs. (9)-(15): a sampled controller, one fmi3DoStep per sample Ts; the C law of trirotor_control (controller/c/smc_tde.c)."
  version="0.2.0"
  generationTool="hand-written C (fmu_src/controller/), trirotor 0.2.0"
  variableNamingConvention="flat">

  <CoSimulation
    modelIdentifier="SmcTdeController"
    needsExecutionTool="false"
    canBeInstantiatedOnlyOncePerProcess="false"
    canGetAndSetFMUState="false"
    canSerializeFMUState="false"
    providesDirectionalDerivatives="false"
    providesAdjointDerivatives="false"
    providesPerElementDependencies="false"
    canHandleVariableCommunicationStepSize="false"
    maxOutputDerivativeOrder="0"
    providesIntermediateUpdate="false"
    mightReturnEarlyFromDoStep="false"
    canReturnEarlyAfterIntermediateUpdate="false"
    hasEventMode="false"
    providesEvaluateDiscreteStates="false"/>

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
    <EnumerationType name="SwitchingFunction">
      <Item name="sign" value="1" description="sign(S), sign(0) = 0: eq. (14)"/>
      <Item name="sat" value="2" description="sat(S / phi_b): boundary layer of width phi_b"/>
      <Item name="tanh" value="3" description="tanh(S / phi_b)"/>
    </EnumerationType>
  </TypeDefinitions>

  <LogCategories>
    <Category name="logEvents" description="Mode changes: instantiation, initialization, termination, reset"/>
    <Category name="logStatusWarning" description="Calls that returned fmi3Warning"/>
    <Category name="logStatusDiscard" description="Calls that returned fmi3Discard (not used)"/>
    <Category name="logStatusError" description="Calls that returned fmi3Error"/>
    <Category name="logStatusFatal" description="Calls that returned fmi3Fatal (not used)"/>
    <Category name="logAll" description="All of the above"/>
  </LogCategories>

  <DefaultExperiment startTime="0" stopTime="10" stepSize="0.003"/>

  <!-- time is the independent variable (FMI 3.0 requires one): t_k = startTime + k Ts. No comments
       inside <ModelVariables>: OMSimulator 3.0's reader stops at them. -->
  <ModelVariables>
    <Float64 name="time" valueReference="50" causality="independent" variability="continuous" description="simulation time: the current sample t_k = startTime + k Ts" unit="s"/>
    <Float64 name="phi" valueReference="0" description="measured Euler angle phi (the plant's output phi)" causality="input" variability="continuous" unit="rad" start="0"/>
    <Float64 name="theta" valueReference="1" description="measured Euler angle theta (the plant's output theta)" causality="input" variability="continuous" unit="rad" start="0"/>
    <Float64 name="psi" valueReference="2" description="measured Euler angle psi (the plant's output psi)" causality="input" variability="continuous" unit="rad" start="0"/>
    <Float64 name="phi_dot" valueReference="3" description="measured Euler-angle rate d(phi)/dt, NOT a body rate (the plant's output phi_dot)" causality="input" variability="continuous" unit="rad/s" start="0"/>
    <Float64 name="theta_dot" valueReference="4" description="measured Euler-angle rate d(theta)/dt, NOT a body rate (the plant's output theta_dot)" causality="input" variability="continuous" unit="rad/s" start="0"/>
    <Float64 name="psi_dot" valueReference="5" description="measured Euler-angle rate d(psi)/dt, NOT a body rate (the plant's output psi_dot)" causality="input" variability="continuous" unit="rad/s" start="0"/>
    <Float64 name="phi_ref" valueReference="6" description="reference angle x1d for phi" causality="input" variability="continuous" unit="rad" start="0"/>
    <Float64 name="theta_ref" valueReference="7" description="reference angle x1d for theta" causality="input" variability="continuous" unit="rad" start="0"/>
    <Float64 name="psi_ref" valueReference="8" description="reference angle x1d for psi" causality="input" variability="continuous" unit="rad" start="0"/>
    <Float64 name="phi_dot_ref" valueReference="9" description="reference rate x2d for phi" causality="input" variability="continuous" unit="rad/s" start="0"/>
    <Float64 name="theta_dot_ref" valueReference="10" description="reference rate x2d for theta" causality="input" variability="continuous" unit="rad/s" start="0"/>
    <Float64 name="psi_dot_ref" valueReference="11" description="reference rate x2d for psi" causality="input" variability="continuous" unit="rad/s" start="0"/>
    <Float64 name="phi_ddot_ref" valueReference="12" description="reference acceleration x2d_dot for phi" causality="input" variability="continuous" unit="rad/s2" start="0"/>
    <Float64 name="theta_ddot_ref" valueReference="13" description="reference acceleration x2d_dot for theta" causality="input" variability="continuous" unit="rad/s2" start="0"/>
    <Float64 name="psi_ddot_ref" valueReference="14" description="reference acceleration x2d_dot for psi" causality="input" variability="continuous" unit="rad/s2" start="0"/>
    <Float64 name="tau_phi_applied" valueReference="15" description="torque on phi that really acted on [t_k, t_k+1) (e.g. after saturation); used by the TDE only when tau_applied_valid is true at DoStep" causality="input" variability="continuous" unit="N.m" start="0"/>
    <Float64 name="tau_theta_applied" valueReference="16" description="torque on theta that really acted on [t_k, t_k+1) (e.g. after saturation); used by the TDE only when tau_applied_valid is true at DoStep" causality="input" variability="continuous" unit="N.m" start="0"/>
    <Float64 name="tau_psi_applied" valueReference="17" description="torque on psi that really acted on [t_k, t_k+1) (e.g. after saturation); used by the TDE only when tau_applied_valid is true at DoStep" causality="input" variability="continuous" unit="N.m" start="0"/>
    <Float64 name="tau_phi" valueReference="18" description="commanded body torque on phi, eqs. (11)-(13), held on [t_k, t_k+1)" causality="output" variability="discrete" initial="calculated" unit="N.m"/>
    <Float64 name="tau_theta" valueReference="19" description="commanded body torque on theta, eqs. (11)-(13), held on [t_k, t_k+1)" causality="output" variability="discrete" initial="calculated" unit="N.m"/>
    <Float64 name="tau_psi" valueReference="20" description="commanded body torque on psi, eqs. (11)-(13), held on [t_k, t_k+1)" causality="output" variability="discrete" initial="calculated" unit="N.m"/>
    <Float64 name="f1" valueReference="21" description="thrust of front rotor 1 for the torque command, exact inverse of eq. (6) with the nominal l1, l2, l3, alpha (attitude part only, may be negative)" causality="output" variability="discrete" initial="calculated" unit="N"/>
    <Float64 name="f2" valueReference="22" description="thrust of front rotor 2 for the torque command, exact inverse of eq. (6) with the nominal l1, l2, l3, alpha (attitude part only, may be negative)" causality="output" variability="discrete" initial="calculated" unit="N"/>
    <Float64 name="f3" valueReference="23" description="thrust of tail rotor 3 for the torque command, exact inverse of eq. (6) with the nominal l1, l2, l3, alpha (attitude part only, may be negative)" causality="output" variability="discrete" initial="calculated" unit="N"/>
    <Float64 name="S_phi" valueReference="24" description="sliding variable S = e' + lam e of phi, eq. (9)" causality="output" variability="discrete" initial="calculated" unit="rad/s"/>
    <Float64 name="S_theta" valueReference="25" description="sliding variable S = e' + lam e of theta, eq. (9)" causality="output" variability="discrete" initial="calculated" unit="rad/s"/>
    <Float64 name="S_psi" valueReference="26" description="sliding variable S = e' + lam e of psi, eq. (9)" causality="output" variability="discrete" initial="calculated" unit="rad/s"/>
    <Float64 name="h_hat_phi" valueReference="27" description="TDE estimate of the lumped disturbance on phi, eq. (15) (0 for the first delay_samples samples and without TDE)" causality="output" variability="discrete" initial="calculated" unit="rad/s2"/>
    <Float64 name="h_hat_theta" valueReference="28" description="TDE estimate of the lumped disturbance on theta, eq. (15) (0 for the first delay_samples samples and without TDE)" causality="output" variability="discrete" initial="calculated" unit="rad/s2"/>
    <Float64 name="h_hat_psi" valueReference="29" description="TDE estimate of the lumped disturbance on psi, eq. (15) (0 for the first delay_samples samples and without TDE)" causality="output" variability="discrete" initial="calculated" unit="rad/s2"/>
    <Float64 name="lam_phi" valueReference="30" description="sliding-surface slope lambda of phi, eq. (9); &gt; 0" causality="parameter" variability="fixed" unit="1/s" min="0" start="10"/>
    <Float64 name="lam_theta" valueReference="31" description="sliding-surface slope lambda of theta, eq. (9); &gt; 0" causality="parameter" variability="fixed" unit="1/s" min="0" start="10"/>
    <Float64 name="lam_psi" valueReference="32" description="sliding-surface slope lambda of psi, eq. (9); &gt; 0" causality="parameter" variability="fixed" unit="1/s" min="0" start="10"/>
    <Float64 name="K_phi" valueReference="33" description="switching gain K of phi, eq. (13); &gt; 0" causality="parameter" variability="fixed" unit="rad/s2" min="0" start="2"/>
    <Float64 name="K_theta" valueReference="34" description="switching gain K of theta, eq. (13); &gt; 0" causality="parameter" variability="fixed" unit="rad/s2" min="0" start="2"/>
    <Float64 name="K_psi" valueReference="35" description="switching gain K of psi, eq. (13); &gt; 0" causality="parameter" variability="fixed" unit="rad/s2" min="0" start="2"/>
    <Float64 name="Ts" valueReference="36" description="sample period; every fmi3DoStep must advance by exactly Ts" causality="parameter" variability="fixed" unit="s" min="0" start="0.003"/>
    <Float64 name="Ix" valueReference="37" description="nominal principal inertia Ix of the control law (Table I); &gt; 0" causality="parameter" variability="fixed" unit="kg.m2" min="0" start="0.111132"/>
    <Float64 name="Iy" valueReference="38" description="nominal principal inertia Iy of the control law (Table I); &gt; 0" causality="parameter" variability="fixed" unit="kg.m2" min="0" start="0.13282"/>
    <Float64 name="Iz" valueReference="39" description="nominal principal inertia Iz of the control law (Table I); &gt; 0" causality="parameter" variability="fixed" unit="kg.m2" min="0" start="0.249039"/>
    <Float64 name="l1" valueReference="40" description="lever arm l1 of eq. (6), for the thrust outputs (Table I); &gt; 0" causality="parameter" variability="fixed" unit="m" min="0" start="0.275"/>
    <Float64 name="l2" valueReference="41" description="lever arm l2 of eq. (6), for the thrust outputs (Table I); &gt; 0" causality="parameter" variability="fixed" unit="m" min="0" start="0.42"/>
    <Float64 name="l3" valueReference="42" description="lever arm l3 of eq. (6), for the thrust outputs (Table I); &gt; 0" causality="parameter" variability="fixed" unit="m" min="0" start="0.52"/>
    <Float64 name="alpha" valueReference="43" description="tail-rotor tilt of eq. (6), for the thrust outputs; in (0, pi)" causality="parameter" variability="fixed" unit="rad" min="0" max="3.1415926535897931" start="0.52359877559829882"/>
    <Float64 name="phi_b" valueReference="44" description="boundary-layer width of sat/tanh switching; 0 = none (sign switching only)" causality="parameter" variability="fixed" unit="rad/s" min="0" start="0"/>
    <Float64 name="cos_theta_min" valueReference="45" description="smallest accepted |cos(theta)| (Euler singularity guard); in (0, 1)" causality="parameter" variability="fixed" min="0" max="1" start="0.05"/>
    <Int32 name="delay_samples" valueReference="46" description="TDE delay n in samples, L = n Ts; 1 .. 16" causality="parameter" variability="fixed" min="1" max="16" start="1"/>
    <Enumeration name="switching" valueReference="47" declaredType="SwitchingFunction" description="switching function sw of eqs. (13)-(14): 1 sign, 2 sat(S/phi_b), 3 tanh(S/phi_b)" causality="parameter" variability="fixed" start="1"/>
    <Boolean name="use_tde" valueReference="48" description="time-delay estimation on (false: plain SMC, h_hat = 0)" causality="parameter" variability="fixed" start="true"/>
    <Boolean name="tau_applied_valid" valueReference="49" description="true: tau_*_applied hold the torque that acted after this sample, and DoStep reports it to the TDE" causality="input" variability="discrete" start="false"/>
    <Int32 name="switching_code" valueReference="51" description="switching as an Integer, for importers that set no Enumeration: 1 sign, 2 sat(S/phi_b), 3 tanh(S/phi_b); one value with switching (setting either sets both, the later wins)" causality="parameter" variability="fixed" min="1" max="3" start="1"/>
  </ModelVariables>

  <ModelStructure>
    <Output valueReference="18" dependencies="0 1 2 3 4 5 6 7 8 9 10 11 12 13 14"/>
    <Output valueReference="19" dependencies="0 1 2 3 4 5 6 7 8 9 10 11 12 13 14"/>
    <Output valueReference="20" dependencies="0 1 2 3 4 5 6 7 8 9 10 11 12 13 14"/>
    <Output valueReference="21" dependencies="0 1 2 3 4 5 6 7 8 9 10 11 12 13 14"/>
    <Output valueReference="22" dependencies="0 1 2 3 4 5 6 7 8 9 10 11 12 13 14"/>
    <Output valueReference="23" dependencies="0 1 2 3 4 5 6 7 8 9 10 11 12 13 14"/>
    <Output valueReference="24" dependencies="0 3 6 9"/>
    <Output valueReference="25" dependencies="1 4 7 10"/>
    <Output valueReference="26" dependencies="2 5 8 11"/>
    <Output valueReference="27" dependencies="3 4 5"/>
    <Output valueReference="28" dependencies="3 4 5"/>
    <Output valueReference="29" dependencies="3 4 5"/>
    <InitialUnknown valueReference="18"/>
    <InitialUnknown valueReference="19"/>
    <InitialUnknown valueReference="20"/>
    <InitialUnknown valueReference="21"/>
    <InitialUnknown valueReference="22"/>
    <InitialUnknown valueReference="23"/>
    <InitialUnknown valueReference="24"/>
    <InitialUnknown valueReference="25"/>
    <InitialUnknown valueReference="26"/>
    <InitialUnknown valueReference="27"/>
    <InitialUnknown valueReference="28"/>
    <InitialUnknown valueReference="29"/>
  </ModelStructure>

</fmiModelDescription>
