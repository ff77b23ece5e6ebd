<mujoco model="mjx_finger">
  <compiler angle="radian" />
  <option timestep="0.001" gravity="0 0 -9.8" iterations="4" ls_iterations="8" />
  <visual>
    <global offwidth="1280" offheight="960" />
  </visual>
  <asset>
    <material name="bone" rgba="0.93 0.89 0.8 1" />
    <material name="pulley" rgba="0.6 0.6 0.6 0.25" />
  </asset>
  <worldbody>
    <camera name="side" quat="0.707107 0.707107 0 0" pos="0.07 -0.62 -0.04" />
    <light name="key_light" pos="0.1 -0.6 0.5" dir="0 0.780869 -0.624695" diffuse="0.8 0.8 0.8" />
    <body name="base">
      <geom name="metacarpal" size="0.0088 0.029" pos="-0.041 0 0" quat="0.707107 0 -0.707107 0" type="capsule" contype="0" conaffinity="0" material="bone" />
      <site name="FS_origin" size="0.0015" pos="-0.065 0.0 0.00889884816906816" />
      <site name="FS_MCP_in" size="0.001" pos="-0.03797117987716305 0.0 0.00889884816906816" />
      <site name="FS_MCP_side" size="0.001" pos="-0.009029705238680375 0.0 -0.05121000315663481" />
      <site name="IO_origin" size="0.0015" pos="-0.065 0.0 0.004107160693416074" />
      <site name="IO_MCP_in" size="0.001" pos="-0.017525159943306026 0.0 0.004107160693416074" />
      <site name="IO_MCP_side" size="0.001" pos="-0.004167556264006327 0.0 -0.023635386072292992" />
      <site name="FP_origin" size="0.0015" pos="-0.065 0.0 0.007529794604596135" />
      <site name="FP_MCP_in" size="0.001" pos="-0.032129459896061044 0.0 0.007529794604596135" />
      <site name="FP_MCP_side" size="0.001" pos="-0.007640519817344933 0.0 -0.04333154113253715" />
      <site name="ED_origin" size="0.0015" pos="-0.065 0.0 0.003201733679444665" />
      <site name="ED_MCP_in" size="0.001" pos="-0.02680949274876176 0.0 0.003201733679444665" />
      <site name="ED_MCP_side" size="0.001" pos="0.006251334396009494 0.0 0.035453079108439485" />
      <body name="proximal">
        <inertial pos="0.049775 0.0 0.0" mass="0.15" diaginertia="1.2387753124999999e-07 0.00012387753124999998 0.00012387753124999998" />
        <joint name="MCP" solreflimit="0.002" range="-0.7853981633974483 1.4835298641951802" damping="0.1" axis="0 1 0" limited="true" />
        <geom name="proximal_bone" size="0.008 0.045775" pos="0.049775 0 0" quat="0.707107 0 -0.707107 0" type="capsule" contype="0" conaffinity="0" mass="0" material="bone" />
        <geom name="FS_MCP_pulley" size="0.026 0.004" quat="0.707107 -0.707107 0 0" type="cylinder" contype="0" conaffinity="0" group="3" mass="0" material="pulley" />
        <geom name="IO_MCP_pulley" size="0.012 0.004" quat="0.707107 -0.707107 0 0" type="cylinder" contype="0" conaffinity="0" group="3" mass="0" material="pulley" />
        <geom name="FP_MCP_pulley" size="0.022 0.004" quat="0.707107 -0.707107 0 0" type="cylinder" contype="0" conaffinity="0" group="3" mass="0" material="pulley" />
        <geom name="ED_MCP_pulley" size="0.018 0.004" quat="0.707107 -0.707107 0 0" type="cylinder" contype="0" conaffinity="0" group="3" mass="0" material="pulley" />
        <site name="MCP_axis" size="0.002" pos="0.0 0.0 0.0" />
        <site name="FS_MCP_out" size="0.001" pos="0.03797117987716305 0.0 0.00889884816906816" />
        <site name="FS_PIP_in" size="0.001" pos="0.07611024074520442 0.0 0.010041299023394606" />
        <site name="FS_PIP_side" size="0.001" pos="0.08792131512692726 0.0 -0.03194954910672089" />
        <site name="IO_MCP_out" size="0.001" pos="0.017525159943306026 0.0 0.004107160693416074" />
        <site name="IO_PIP_in" size="0.001" pos="0.08519098828083624 0.0 0.004338062061441486" />
        <site name="IO_PIP_side" size="0.001" pos="0.10639040286651337 0.0 0.018793852415718168" />
        <site name="FP_MCP_out" size="0.001" pos="0.032129459896061044 0.0 0.007529794604596135" />
        <site name="FP_PIP_in" size="0.001" pos="0.07059500327348783 0.0 0.012403957617134512" />
        <site name="FP_PIP_side" size="0.001" pos="0.08518515398032192 0.0 -0.03946709007300816" />
        <site name="ED_MCP_out" size="0.001" pos="0.02680949274876176 0.0 0.003201733679444665" />
        <site name="ED_PIP_in" size="0.001" pos="0.08795653393794718 0.0 0.003502551308407856" />
        <site name="ED_PIP_side" size="0.001" pos="0.1050729412744229 0.0 0.015174156440450847" />
        <site name="ED_T1_origin" size="0.0012" pos="0.106567 0.0 0.005967" />
        <site name="ED_T2_origin" size="0.0012" pos="0.090708 0.0 0.01395" />
        <site name="ED_T3_origin" size="0.0012" pos="0.109092 0.0 -0.005854" />
        <site name="ED_T4_origin" size="0.0012" pos="0.094589 0.0 -0.01229" />
        <body name="middle" pos="0.09955 0.0 0.0">
          <inertial pos="0.033435 0.0 0.0" mass="0.06" diaginertia="2.2357984499999997e-08 2.2357984499999996e-05 2.2357984499999996e-05" />
          <joint name="PIP" solreflimit="0.002" range="-0.6981317007977318 2.0943951023931953" damping="0.1" axis="0 1 0" limited="true" />
          <geom name="middle_bone" size="0.0072 0.029435" pos="0.033435 0 0" quat="0.707107 0 -0.707107 0" type="capsule" contype="0" conaffinity="0" mass="0" material="bone" />
          <geom name="FS_PIP_pulley" size="0.017 0.004" quat="0.707107 -0.707107 0 0" type="cylinder" contype="0" conaffinity="0" group="3" mass="0" material="pulley" />
          <geom name="IO_PIP_pulley" size="0.01 0.004" quat="0.707107 -0.707107 0 0" type="cylinder" contype="0" conaffinity="0" group="3" mass="0" material="pulley" />
          <geom name="FP_PIP_pulley" size="0.021 0.004" quat="0.707107 -0.707107 0 0" type="cylinder" contype="0" conaffinity="0" group="3" mass="0" material="pulley" />
          <geom name="ED_PIP_pulley" size="0.008074 0.004" quat="0.707107 -0.707107 0 0" type="cylinder" contype="0" conaffinity="0" group="3" mass="0" material="pulley" />
          <site name="PIP_axis" size="0.002" pos="0.0 0.0 0.0" />
          <site name="FS_PIP_out" size="0.001" pos="0.02343975925479557 0.0 0.010041299023394606" />
          <site name="FS_insertion" size="0.0015" pos="0.022 0.0 -0.004" />
          <site name="IO_PIP_out" size="0.001" pos="0.014359011719163754 0.0 0.004338062061441486" />
          <site name="IO_insertion" size="0.0015" pos="0.022 0.0 0.004" />
          <site name="FP_PIP_out" size="0.001" pos="0.028954996726512174 0.0 0.012403957617134512" />
          <site name="FP_DIP_in" size="0.001" pos="0.05082328902120224 0.0 0.008154941248282036" />
          <site name="FP_DIP_side" size="0.001" pos="0.05720407944339031 0.0 -0.021967475498866733" />
          <site name="ED_PIP_out" size="0.001" pos="0.011593466062052816 0.0 0.003502551308407856" />
          <site name="ED_insertion" size="0.0015" pos="0.012 0.0 0.004" />
          <body name="distal" pos="0.06687 0.0 0.0">
            <inertial pos="0.021455 0.0 0.0" mass="0.025" diaginertia="3.8359752083333334e-09 3.835975208333333e-06 3.835975208333333e-06" />
            <joint name="DIP" solreflimit="0.002" range="-0.08726646259971647 1.7453292519943295" damping="0.05" axis="0 1 0" limited="true" />
            <geom name="distal_bone" size="0.0064 0.017455" pos="0.021455 0 0" quat="0.707107 0 -0.707107 0" type="capsule" contype="0" conaffinity="0" mass="0" material="bone" />
            <geom name="fingertip_pad" size="0.0064" pos="0.03891 0 0" contype="0" conaffinity="0" mass="0" material="bone" />
            <geom name="FP_DIP_pulley" size="0.012 0.004" quat="0.707107 -0.707107 0 0" type="cylinder" contype="0" conaffinity="0" group="3" mass="0" material="pulley" />
            <site name="DIP_axis" size="0.002" pos="0.0 0.0 0.0" />
            <site name="fingertip" size="0.003" pos="0.04291 0.0 0.0" />
            <site name="FP_DIP_out" size="0.001" pos="0.016046710978797753 0.0 0.008154941248282036" />
            <site name="FP_insertion" size="0.0015" pos="0.02 0.0 -0.004" />
            <site name="ED_T1_insertion" size="0.0012" pos="-0.005401 0.0 -0.010012" />
            <site name="ED_T2_insertion" size="0.0012" pos="0.00982 0.0 0.009333" />
            <site name="ED_T3_insertion" size="0.0012" pos="0.000296 0.0 0.004171" />
            <site name="ED_T4_insertion" size="0.0012" pos="-0.005381 0.0 0.002056" />
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <tendon>
    <spatial name="FS" width="0.0012" rgba="0.2 0.7 0.3 1" springlength="0.263939">
      <site site="FS_origin" />
      <site site="FS_MCP_in" />
      <geom geom="FS_MCP_pulley" sidesite="FS_MCP_side" />
      <site site="FS_MCP_out" />
      <site site="FS_PIP_in" />
      <geom geom="FS_PIP_pulley" sidesite="FS_PIP_side" />
      <site site="FS_PIP_out" />
      <site site="FS_insertion" />
    </spatial>
    <spatial name="IO" width="0.0012" rgba="0.9 0.75 0.1 1" springlength="0.203748">
      <site site="IO_origin" />
      <site site="IO_MCP_in" />
      <geom geom="IO_MCP_pulley" sidesite="IO_MCP_side" />
      <site site="IO_MCP_out" />
      <site site="IO_PIP_in" />
      <geom geom="IO_PIP_pulley" sidesite="IO_PIP_side" />
      <site site="IO_PIP_out" />
      <site site="IO_insertion" />
    </spatial>
    <spatial name="FP" width="0.0012" rgba="0.85 0.2 0.2 1" springlength="0.348369">
      <site site="FP_origin" />
      <site site="FP_MCP_in" />
      <geom geom="FP_MCP_pulley" sidesite="FP_MCP_side" />
      <site site="FP_MCP_out" />
      <site site="FP_PIP_in" />
      <geom geom="FP_PIP_pulley" sidesite="FP_PIP_side" />
      <site site="FP_PIP_out" />
      <site site="FP_DIP_in" />
      <geom geom="FP_DIP_pulley" sidesite="FP_DIP_side" />
      <site site="FP_DIP_out" />
      <site site="FP_insertion" />
    </spatial>
    <spatial name="ED" width="0.0012" rgba="0.15 0.35 0.85 1" springlength="0.456196">
      <site site="ED_origin" />
      <site site="ED_MCP_in" />
      <geom geom="ED_MCP_pulley" sidesite="ED_MCP_side" />
      <site site="ED_MCP_out" />
      <site site="ED_PIP_in" />
      <geom geom="ED_PIP_pulley" sidesite="ED_PIP_side" />
      <site site="ED_PIP_out" />
      <site site="ED_insertion" />
      <pulley divisor="1" />
      <site site="ED_T1_origin" />
      <site site="ED_T1_insertion" />
      <pulley divisor="1" />
      <site site="ED_T2_origin" />
      <site site="ED_T2_insertion" />
      <pulley divisor="1" />
      <site site="ED_T3_origin" />
      <site site="ED_T3_insertion" />
      <pulley divisor="1" />
      <site site="ED_T4_origin" />
      <site site="ED_T4_insertion" />
    </spatial>
  </tendon>
  <actuator>
    <general name="FS" tendon="FS" ctrlrange="0 40" ctrllimited="true" gear="-1" />
    <general name="IO" tendon="IO" ctrlrange="0 40" ctrllimited="true" gear="-1" />
    <general name="FP" tendon="FP" ctrlrange="0 40" ctrllimited="true" gear="-1" />
    <general name="ED" tendon="ED" ctrlrange="0 40" ctrllimited="true" gear="-1" />
  </actuator>
</mujoco>
