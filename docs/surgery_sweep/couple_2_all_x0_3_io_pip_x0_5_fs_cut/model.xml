<mujoco model="mjx_finger">
  <compiler angle="radian"/>

  <option timestep="0.001" impratio="10" gravity="0 0 -9.8" cone="elliptic" iterations="50" noslip_iterations="10"/>

  <visual>
    <global offwidth="1280" offheight="960"/>
  </visual>

  <asset>
    <material name="bone" rgba="0.93 0.89 0.8 1"/>
    <material name="pulley" rgba="0.6 0.6 0.6 0.25"/>
  </asset>

  <worldbody>
    <camera name="side" quat="0.707107 0.707107 0 0" pos="0.07 -0.62 -0.04"/>
    <light name="key_light" pos="0.1 -0.6 0.5" dir="0 0.780869 -0.624695" diffuse="0.8 0.8 0.8"/>
    <body name="base">
      <geom name="metacarpal" size="0.0088 0.029" pos="-0.041 0 0" quat="0.707107 0 -0.707107 0" type="capsule" contype="0" conaffinity="0" material="bone"/>
      <site name="FS_origin" size="0.0015" pos="-0.065 0 0.00889885"/>
      <site name="FS_MCP_in" size="0.001" pos="-0.0379712 0 0.00889885"/>
      <site name="FS_MCP_side" size="0.001" pos="-0.00902971 0 -0.05121"/>
      <site name="IO_origin" size="0.0015" pos="-0.065 0 0.00410716"/>
      <site name="IO_MCP_in" size="0.001" pos="-0.0175252 0 0.00410716"/>
      <site name="IO_MCP_side" size="0.001" pos="-0.00416756 0 -0.0236354"/>
      <site name="FP_origin" size="0.0015" pos="-0.065 0 0.00752979"/>
      <site name="FP_MCP_in" size="0.001" pos="-0.0321295 0 0.00752979"/>
      <site name="FP_MCP_side" size="0.001" pos="-0.00764052 0 -0.0433315"/>
      <site name="ED_origin" size="0.0015" pos="-0.065 0 0.00320173"/>
      <site name="ED_MCP_in" size="0.001" pos="-0.0268095 0 0.00320173"/>
      <site name="ED_MCP_side" size="0.001" pos="0.00625133 0 0.0354531"/>
      <body name="proximal">
        <inertial pos="0.049775 0 0" mass="0.15" diaginertia="1.23878e-07 0.000123878 0.000123878"/>
        <joint name="MCP" solreflimit="0.002" range="-0.785398 1.48353" damping="0.1" axis="0 1 0" limited="true"/>
        <geom name="proximal_bone" size="0.008 0.045775" pos="0.049775 0 0" quat="0.707107 0 -0.707107 0" type="capsule" contype="0" conaffinity="0" mass="0" material="bone"/>
        <geom name="FS_MCP_pulley" size="0.026 0.004" quat="0.707107 -0.707107 0 0" type="cylinder" contype="0" conaffinity="0" group="3" mass="0" material="pulley"/>
        <geom name="IO_MCP_pulley" size="0.012 0.004" quat="0.707107 -0.707107 0 0" type="cylinder" contype="0" conaffinity="0" group="3" mass="0" material="pulley"/>
        <geom name="FP_MCP_pulley" size="0.022 0.004" quat="0.707107 -0.707107 0 0" type="cylinder" contype="0" conaffinity="0" group="3" mass="0" material="pulley"/>
        <geom name="ED_MCP_pulley" size="0.018 0.004" quat="0.707107 -0.707107 0 0" type="cylinder" contype="0" conaffinity="0" group="3" mass="0" material="pulley"/>
        <site name="MCP_axis" size="0.002"/>
        <site name="FS_MCP_out" size="0.001" pos="0.0379712 0 0.00889885"/>
        <site name="FS_PIP_in" size="0.001" pos="0.0761102 0 0.0100413"/>
        <site name="FS_PIP_side" size="0.001" pos="0.0879213 0 -0.0319495"/>
        <site name="IO_MCP_out" size="0.001" pos="0.0175252 0 0.00410716"/>
        <site name="IO_PIP_in" size="0.001" pos="0.0923705 0 0.00216903"/>
        <site name="IO_PIP_side" size="0.001" pos="0.10297 0 0.00939693"/>
        <site name="FP_MCP_out" size="0.001" pos="0.0321295 0 0.00752979"/>
        <site name="FP_PIP_in" size="0.001" pos="0.070595 0 0.012404"/>
        <site name="FP_PIP_side" size="0.001" pos="0.0851852 0 -0.0394671"/>
        <site name="ED_MCP_out" size="0.001" pos="0.0268095 0 0.00320173"/>
        <site name="ED_PIP_in" size="0.001" pos="0.0879565 0 0.00350255"/>
        <site name="ED_PIP_side" size="0.001" pos="0.105073 0 0.0151742"/>
        <site name="ED_T1_origin" size="0.0012" pos="0.106567 0 0.005967"/>
        <site name="ED_T2_origin" size="0.0012" pos="0.090708 0 0.01395"/>
        <site name="ED_T3_origin" size="0.0012" pos="0.109092 0 -0.005854"/>
        <site name="ED_T4_origin" size="0.0012" pos="0.094589 0 -0.01229"/>
        <body name="middle" pos="0.09955 0 0">
          <inertial pos="0.033435 0 0" mass="0.06" diaginertia="2.2358e-08 2.2358e-05 2.2358e-05"/>
          <joint name="PIP" solreflimit="0.002" range="-0.698132 2.0944" damping="0.1" axis="0 1 0" limited="true"/>
          <geom name="middle_bone" size="0.0072 0.029435" pos="0.033435 0 0" quat="0.707107 0 -0.707107 0" type="capsule" contype="0" conaffinity="0" mass="0" material="bone"/>
          <geom name="FS_PIP_pulley" size="0.017 0.004" quat="0.707107 -0.707107 0 0" type="cylinder" contype="0" conaffinity="0" group="3" mass="0" material="pulley"/>
          <geom name="IO_PIP_pulley" size="0.005 0.004" quat="0.707107 -0.707107 0 0" type="cylinder" contype="0" conaffinity="0" group="3" mass="0" material="pulley"/>
          <geom name="FP_PIP_pulley" size="0.021 0.004" quat="0.707107 -0.707107 0 0" type="cylinder" contype="0" conaffinity="0" group="3" mass="0" material="pulley"/>
          <geom name="ED_PIP_pulley" size="0.008074 0.004" quat="0.707107 -0.707107 0 0" type="cylinder" contype="0" conaffinity="0" group="3" mass="0" material="pulley"/>
          <site name="PIP_axis" size="0.002"/>
          <site name="FS_PIP_out" size="0.001" pos="0.0234398 0 0.0100413"/>
          <site name="FS_insertion" size="0.0015" pos="0.022 0 -0.004"/>
          <site name="IO_PIP_out" size="0.001" pos="0.00717951 0 0.00216903"/>
          <site name="IO_insertion" size="0.0015" pos="0.022 0 0.004"/>
          <site name="FP_PIP_out" size="0.001" pos="0.028955 0 0.012404"/>
          <site name="FP_DIP_in" size="0.001" pos="0.0508233 0 0.00815494"/>
          <site name="FP_DIP_side" size="0.001" pos="0.0572041 0 -0.0219675"/>
          <site name="ED_PIP_out" size="0.001" pos="0.0115935 0 0.00350255"/>
          <site name="ED_insertion" size="0.0015" pos="0.012 0 0.004"/>
          <body name="distal" pos="0.06687 0 0">
            <inertial pos="0.021455 0 0" mass="0.025" diaginertia="3.83598e-09 3.83598e-06 3.83598e-06"/>
            <joint name="DIP" solreflimit="0.002" range="-0.0872665 1.74533" damping="0.05" axis="0 1 0" limited="true"/>
            <geom name="distal_bone" size="0.0064 0.017455" pos="0.021455 0 0" quat="0.707107 0 -0.707107 0" type="capsule" contype="0" conaffinity="0" mass="0" material="bone"/>
            <geom name="fingertip_pad" size="0.0064" pos="0.03891 0 0" conaffinity="0" solref="0.01" mass="0" material="bone"/>
            <geom name="FP_DIP_pulley" size="0.012 0.004" quat="0.707107 -0.707107 0 0" type="cylinder" contype="0" conaffinity="0" group="3" mass="0" material="pulley"/>
            <site name="DIP_axis" size="0.002"/>
            <site name="fingertip" size="0.003" pos="0.04291 0 0"/>
            <site name="FP_DIP_out" size="0.001" pos="0.0160467 0 0.00815494"/>
            <site name="FP_insertion" size="0.0015" pos="0.02 0 -0.004"/>
            <site name="ED_T1_insertion" size="0.0012" pos="-0.005401 0 -0.010012"/>
            <site name="ED_T2_insertion" size="0.0012" pos="0.00982 0 0.009333"/>
            <site name="ED_T3_insertion" size="0.0012" pos="0.000296 0 0.004171"/>
            <site name="ED_T4_insertion" size="0.0012" pos="-0.005381 0 0.002056"/>
          </body>
        </body>
      </body>
    </body>
    <body name="key" pos="0.075 0 -0.075" gravcomp="1">
      <joint name="key" type="slide" solreflimit="0.002" stiffness="500" range="-0.02 0" damping="10" limited="true"/>
      <geom name="key_top" size="0.06 0.015 0.02" pos="0.06 0 -0.02" type="box" contype="0" solref="0.01" rgba="0.97 0.97 0.95 1" mass="0.05"/>
      <site name="key_top" size="0.002" pos="0.06 0 0"/>
    </body>
  </worldbody>

  <tendon>
    <spatial name="FS" width="0.0012" rgba="0.2 0.7 0.3 0.15" springlength="0.263939">
      <site site="FS_origin"/>
      <site site="FS_MCP_in"/>
      <geom geom="FS_MCP_pulley" sidesite="FS_MCP_side"/>
      <site site="FS_MCP_out"/>
      <site site="FS_PIP_in"/>
      <geom geom="FS_PIP_pulley" sidesite="FS_PIP_side"/>
      <site site="FS_PIP_out"/>
      <site site="FS_insertion"/>
    </spatial>
    <spatial name="IO" width="0.0012" rgba="0.9 0.75 0.1 1" springlength="0.203748">
      <site site="IO_origin"/>
      <site site="IO_MCP_in"/>
      <geom geom="IO_MCP_pulley" sidesite="IO_MCP_side"/>
      <site site="IO_MCP_out"/>
      <site site="IO_PIP_in"/>
      <geom geom="IO_PIP_pulley" sidesite="IO_PIP_side"/>
      <site site="IO_PIP_out"/>
      <site site="IO_insertion"/>
    </spatial>
    <spatial name="FP" width="0.0012" rgba="0.85 0.2 0.2 1" springlength="0.348369">
      <site site="FP_origin"/>
      <site site="FP_MCP_in"/>
      <geom geom="FP_MCP_pulley" sidesite="FP_MCP_side"/>
      <site site="FP_MCP_out"/>
      <site site="FP_PIP_in"/>
      <geom geom="FP_PIP_pulley" sidesite="FP_PIP_side"/>
      <site site="FP_PIP_out"/>
      <site site="FP_DIP_in"/>
      <geom geom="FP_DIP_pulley" sidesite="FP_DIP_side"/>
      <site site="FP_DIP_out"/>
      <site site="FP_insertion"/>
    </spatial>
    <spatial name="ED" width="0.0012" rgba="0.15 0.35 0.85 1" springlength="0.456196">
      <site site="ED_origin"/>
      <site site="ED_MCP_in"/>
      <geom geom="ED_MCP_pulley" sidesite="ED_MCP_side"/>
      <site site="ED_MCP_out"/>
      <site site="ED_PIP_in"/>
      <geom geom="ED_PIP_pulley" sidesite="ED_PIP_side"/>
      <site site="ED_PIP_out"/>
      <site site="ED_insertion"/>
      <pulley divisor="1"/>
      <site site="ED_T1_origin"/>
      <site site="ED_T1_insertion"/>
      <pulley divisor="1"/>
      <site site="ED_T2_origin"/>
      <site site="ED_T2_insertion"/>
      <pulley divisor="1"/>
      <site site="ED_T3_origin"/>
      <site site="ED_T3_insertion"/>
      <pulley divisor="1"/>
      <site site="ED_T4_origin"/>
      <site site="ED_T4_insertion"/>
    </spatial>
  </tendon>

  <equality>

    <tendon name="couple_FP_FS" tendon1="FP" tendon2="FS" polycoef="0.00677678 2 0 0 0" solref="0.01"/>
  </equality>

  <actuator>
    <general name="FS" tendon="FS" ctrlrange="0 1e-06" ctrllimited="true" gear="-1" gainprm="0"/>
    <general name="IO" tendon="IO" ctrlrange="0 12" ctrllimited="true" gear="-1"/>
    <general name="FP" tendon="FP" ctrlrange="0 12" ctrllimited="true" gear="-1"/>
    <general name="ED" tendon="ED" ctrlrange="0 12" ctrllimited="true" gear="-1"/>
  </actuator>
</mujoco>
