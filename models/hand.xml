<mujoco model="mjx_hand">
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
    <camera name="side" quat="0 0 0.707107 0.707107" pos="0.07 0.62 -0.04" />
    <camera name="oblique" quat="0.378943 0.237491 0.474982 0.757886" pos="0.45 0.2795 0.25" />
    <light name="key_light" pos="0.1 0.6 0.5" dir="0 -0.780869 -0.624695" diffuse="0.8 0.8 0.8" />
    <body name="palm">
      <geom name="palm" size="0.03 0.0855 0.009" pos="-0.045 -0.0705 0" type="box" contype="0" conaffinity="0" material="bone" />
      <body name="index_base">
        <geom name="index_metacarpal" size="0.0088 0.029" pos="-0.041 0 0" quat="0.707107 0 -0.707107 0" type="capsule" contype="0" conaffinity="0" material="bone" />
        <site name="index_FS_origin" size="0.0015" pos="-0.065 0.0 0.00889884816906816" />
        <site name="index_FS_MCP_in" size="0.001" pos="-0.03797117987716305 0.0 0.00889884816906816" />
        <site name="index_FS_MCP_side" size="0.001" pos="-0.009029705238680375 0.0 -0.05121000315663481" />
        <site name="index_IOr_origin" size="0.0015" pos="-0.065 0.0175 0.004107160693416074" />
        <site name="index_IOr_MCP_in" size="0.001" pos="-0.017525159943306026 0.0175 0.004107160693416074" />
        <site name="index_IOr_MCP_side" size="0.001" pos="-0.004167556264006327 0.0175 -0.023635386072292992" />
        <site name="index_IOu_origin" size="0.0015" pos="-0.065 -0.0175 0.004107160693416074" />
        <site name="index_IOu_MCP_in" size="0.001" pos="-0.017525159943306026 -0.0175 0.004107160693416074" />
        <site name="index_IOu_MCP_side" size="0.001" pos="-0.004167556264006327 -0.0175 -0.023635386072292992" />
        <site name="index_FP_origin" size="0.0015" pos="-0.065 0.0 0.007529794604596135" />
        <site name="index_FP_MCP_in" size="0.001" pos="-0.032129459896061044 0.0 0.007529794604596135" />
        <site name="index_FP_MCP_side" size="0.001" pos="-0.007640519817344933 0.0 -0.04333154113253715" />
        <site name="index_ED_origin" size="0.0015" pos="-0.065 0.0 0.003201733679444665" />
        <site name="index_ED_MCP_in" size="0.001" pos="-0.02680949274876176 0.0 0.003201733679444665" />
        <site name="index_ED_MCP_side" size="0.001" pos="0.006251334396009494 0.0 0.035453079108439485" />
        <body name="index_proximal">
          <inertial pos="0.049775 0.0 0.0" mass="0.15" diaginertia="1.2387753124999999e-07 0.00012387753124999998 0.00012387753124999998" />
          <joint name="index_MCP" solreflimit="0.002" range="-0.7853981633974483 1.4835298641951802" damping="0.1" axis="0 1 0" limited="true" />
          <joint name="index_MCP_abd" solreflimit="0.002" range="-0.3490658503988659 0.3490658503988659" damping="0.1" limited="true" />
          <geom name="index_proximal_bone" size="0.008 0.045775" pos="0.049775 0 0" quat="0.707107 0 -0.707107 0" type="capsule" contype="0" conaffinity="0" mass="0" material="bone" />
          <geom name="index_FS_MCP_pulley" size="0.026 0.004" quat="0.707107 -0.707107 0 0" type="cylinder" contype="0" conaffinity="0" group="3" mass="0" material="pulley" />
          <geom name="index_IOr_MCP_pulley" size="0.012 0.004" pos="0 0.0175 0" quat="0.707107 -0.707107 0 0" type="cylinder" contype="0" conaffinity="0" group="3" mass="0" material="pulley" />
          <geom name="index_IOu_MCP_pulley" size="0.012 0.004" pos="0 -0.0175 0" quat="0.707107 -0.707107 0 0" type="cylinder" contype="0" conaffinity="0" group="3" mass="0" material="pulley" />
          <geom name="index_FP_MCP_pulley" size="0.022 0.004" quat="0.707107 -0.707107 0 0" type="cylinder" contype="0" conaffinity="0" group="3" mass="0" material="pulley" />
          <geom name="index_ED_MCP_pulley" size="0.018 0.004" quat="0.707107 -0.707107 0 0" type="cylinder" contype="0" conaffinity="0" group="3" mass="0" material="pulley" />
          <site name="index_MCP_axis" size="0.002" pos="0.0 0.0 0.0" />
          <site name="index_FS_MCP_out" size="0.001" pos="0.03797117987716305 0.0 0.00889884816906816" />
          <site name="index_FS_PIP_in" size="0.001" pos="0.07611024074520442 0.0 0.010041299023394606" />
          <site name="index_FS_PIP_side" size="0.001" pos="0.08792131512692726 0.0 -0.03194954910672089" />
          <site name="index_IOr_MCP_out" size="0.001" pos="0.017525159943306026 0.0175 0.004107160693416074" />
          <site name="index_IOr_PIP_in" size="0.001" pos="0.08519098828083624 0.0175 0.004338062061441486" />
          <site name="index_IOr_PIP_side" size="0.001" pos="0.10639040286651337 0.0175 0.018793852415718168" />
          <site name="index_IOu_MCP_out" size="0.001" pos="0.017525159943306026 -0.0175 0.004107160693416074" />
          <site name="index_IOu_PIP_in" size="0.001" pos="0.08519098828083624 -0.0175 0.004338062061441486" />
          <site name="index_IOu_PIP_side" size="0.001" pos="0.10639040286651337 -0.0175 0.018793852415718168" />
          <site name="index_FP_MCP_out" size="0.001" pos="0.032129459896061044 0.0 0.007529794604596135" />
          <site name="index_FP_PIP_in" size="0.001" pos="0.07059500327348783 0.0 0.012403957617134512" />
          <site name="index_FP_PIP_side" size="0.001" pos="0.08518515398032192 0.0 -0.03946709007300816" />
          <site name="index_ED_MCP_out" size="0.001" pos="0.02680949274876176 0.0 0.003201733679444665" />
          <site name="index_ED_PIP_in" size="0.001" pos="0.08795653393794718 0.0 0.003502551308407856" />
          <site name="index_ED_PIP_side" size="0.001" pos="0.1050729412744229 0.0 0.015174156440450847" />
          <site name="index_ED_T1_origin" size="0.0012" pos="0.106567 0.0 0.005967" />
          <site name="index_ED_T2_origin" size="0.0012" pos="0.090708 0.0 0.01395" />
          <site name="index_ED_T3_origin" size="0.0012" pos="0.109092 0.0 -0.005854" />
          <site name="index_ED_T4_origin" size="0.0012" pos="0.094589 0.0 -0.01229" />
          <body name="index_middle" pos="0.09955 0.0 0.0">
            <inertial pos="0.033435 0.0 0.0" mass="0.06" diaginertia="2.2357984499999997e-08 2.2357984499999996e-05 2.2357984499999996e-05" />
            <joint name="index_PIP" solreflimit="0.002" range="-0.6981317007977318 2.0943951023931953" damping="0.1" axis="0 1 0" limited="true" />
            <geom name="index_middle_bone" size="0.0072 0.029435" pos="0.033435 0 0" quat="0.707107 0 -0.707107 0" type="capsule" contype="0" conaffinity="0" mass="0" material="bone" />
            <geom name="index_FS_PIP_pulley" size="0.017 0.004" quat="0.707107 -0.707107 0 0" type="cylinder" contype="0" conaffinity="0" group="3" mass="0" material="pulley" />
            <geom name="index_IOr_PIP_pulley" size="0.01 0.004" pos="0 0.0175 0" quat="0.707107 -0.707107 0 0" type="cylinder" contype="0" conaffinity="0" group="3" mass="0" material="pulley" />
            <geom name="index_IOu_PIP_pulley" size="0.01 0.004" pos="0 -0.0175 0" quat="0.707107 -0.707107 0 0" type="cylinder" contype="0" conaffinity="0" group="3" mass="0" material="pulley" />
            <geom name="index_FP_PIP_pulley" size="0.021 0.004" quat="0.707107 -0.707107 0 0" type="cylinder" contype="0" conaffinity="0" group="3" mass="0" material="pulley" />
            <geom name="index_ED_PIP_pulley" size="0.008074 0.004" quat="0.707107 -0.707107 0 0" type="cylinder" contype="0" conaffinity="0" group="3" mass="0" material="pulley" />
            <site name="index_PIP_axis" size="0.002" pos="0.0 0.0 0.0" />
            <site name="index_FS_PIP_out" size="0.001" pos="0.02343975925479557 0.0 0.010041299023394606" />
            <site name="index_FS_insertion" size="0.0015" pos="0.022 0.0 -0.004" />
            <site name="index_IOr_PIP_out" size="0.001" pos="0.014359011719163754 0.0175 0.004338062061441486" />
            <site name="index_IOr_insertion" size="0.0015" pos="0.022 0.0175 0.004" />
            <site name="index_IOu_PIP_out" size="0.001" pos="0.014359011719163754 -0.0175 0.004338062061441486" />
            <site name="index_IOu_insertion" size="0.0015" pos="0.022 -0.0175 0.004" />
            <site name="index_FP_PIP_out" size="0.001" pos="0.028954996726512174 0.0 0.012403957617134512" />
            <site name="index_FP_DIP_in" size="0.001" pos="0.05082328902120224 0.0 0.008154941248282036" />
            <site name="index_FP_DIP_side" size="0.001" pos="0.05720407944339031 0.0 -0.021967475498866733" />
            <site name="index_ED_PIP_out" size="0.001" pos="0.011593466062052816 0.0 0.003502551308407856" />
            <site name="index_ED_insertion" size="0.0015" pos="0.012 0.0 0.004" />
            <body name="index_distal" pos="0.06687 0.0 0.0">
              <inertial pos="0.021455 0.0 0.0" mass="0.025" diaginertia="3.8359752083333334e-09 3.835975208333333e-06 3.835975208333333e-06" />
              <joint name="index_DIP" solreflimit="0.002" range="-0.08726646259971647 1.7453292519943295" damping="0.05" axis="0 1 0" limited="true" />
              <geom name="index_distal_bone" size="0.0064 0.017455" pos="0.021455 0 0" quat="0.707107 0 -0.707107 0" type="capsule" contype="0" conaffinity="0" mass="0" material="bone" />
              <geom name="index_fingertip_pad" size="0.0064" pos="0.03891 0 0" contype="0" conaffinity="0" mass="0" material="bone" />
              <geom name="index_FP_DIP_pulley" size="0.012 0.004" quat="0.707107 -0.707107 0 0" type="cylinder" contype="0" conaffinity="0" group="3" mass="0" material="pulley" />
              <site name="index_DIP_axis" size="0.002" pos="0.0 0.0 0.0" />
              <site name="index_fingertip" size="0.003" pos="0.04291 0.0 0.0" />
              <site name="index_FP_DIP_out" size="0.001" pos="0.016046710978797753 0.0 0.008154941248282036" />
              <site name="index_FP_insertion" size="0.0015" pos="0.02 0.0 -0.004" />
              <site name="index_ED_T1_insertion" size="0.0012" pos="-0.005401 0.0 -0.010012" />
              <site name="index_ED_T2_insertion" size="0.0012" pos="0.00982 0.0 0.009333" />
              <site name="index_ED_T3_insertion" size="0.0012" pos="0.000296 0.0 0.004171" />
              <site name="index_ED_T4_insertion" size="0.0012" pos="-0.005381 0.0 0.002056" />
            </body>
          </body>
        </body>
      </body>
      <body name="middle_base" pos="0 -0.047 0">
        <geom name="middle_metacarpal" size="0.0088 0.029" pos="-0.041 0 0" quat="0.707107 0 -0.707107 0" type="capsule" contype="0" conaffinity="0" material="bone" />
        <site name="middle_FS_origin" size="0.0015" pos="-0.065 0.0 0.00889884816906816" />
        <site name="middle_FS_MCP_in" size="0.001" pos="-0.03797117987716305 0.0 0.00889884816906816" />
        <site name="middle_FS_MCP_side" size="0.001" pos="-0.009029705238680375 0.0 -0.05121000315663481" />
        <site name="middle_IOr_origin" size="0.0015" pos="-0.065 0.0175 0.004107160693416074" />
        <site name="middle_IOr_MCP_in" size="0.001" pos="-0.017525159943306026 0.0175 0.004107160693416074" />
        <site name="middle_IOr_MCP_side" size="0.001" pos="-0.004167556264006327 0.0175 -0.023635386072292992" />
        <site name="middle_IOu_origin" size="0.0015" pos="-0.065 -0.0175 0.004107160693416074" />
        <site name="middle_IOu_MCP_in" size="0.001" pos="-0.017525159943306026 -0.0175 0.004107160693416074" />
        <site name="middle_IOu_MCP_side" size="0.001" pos="-0.004167556264006327 -0.0175 -0.023635386072292992" />
        <site name="middle_FP_origin" size="0.0015" pos="-0.065 0.0 0.007529794604596135" />
        <site name="middle_FP_MCP_in" size="0.001" pos="-0.032129459896061044 0.0 0.007529794604596135" />
        <site name="middle_FP_MCP_side" size="0.001" pos="-0.007640519817344933 0.0 -0.04333154113253715" />
        <site name="middle_ED_origin" size="0.0015" pos="-0.065 0.0 0.003201733679444665" />
        <site name="middle_ED_MCP_in" size="0.001" pos="-0.02680949274876176 0.0 0.003201733679444665" />
        <site name="middle_ED_MCP_side" size="0.001" pos="0.006251334396009494 0.0 0.035453079108439485" />
        <body name="middle_proximal">
          <inertial pos="0.05404142857142858 0.0 0.0" mass="0.16285714285714287" diaginertia="1.5854012582507295e-07 0.00015854012582507295 0.00015854012582507295" />
          <joint name="middle_MCP" solreflimit="0.002" range="-0.7853981633974483 1.4835298641951802" damping="0.1" axis="0 1 0" limited="true" />
          <joint name="middle_MCP_abd" solreflimit="0.002" range="-0.3490658503988659 0.3490658503988659" damping="0.1" limited="true" />
          <geom name="middle_proximal_bone" size="0.008 0.0500414" pos="0.0540414 0 0" quat="0.707107 0 -0.707107 0" type="capsule" contype="0" conaffinity="0" mass="0" material="bone" />
          <geom name="middle_FS_MCP_pulley" size="0.026 0.004" quat="0.707107 -0.707107 0 0" type="cylinder" contype="0" conaffinity="0" group="3" mass="0" material="pulley" />
          <geom name="middle_IOr_MCP_pulley" size="0.012 0.004" pos="0 0.0175 0" quat="0.707107 -0.707107 0 0" type="cylinder" contype="0" conaffinity="0" group="3" mass="0" material="pulley" />
          <geom name="middle_IOu_MCP_pulley" size="0.012 0.004" pos="0 -0.0175 0" quat="0.707107 -0.707107 0 0" type="cylinder" contype="0" conaffinity="0" group="3" mass="0" material="pulley" />
          <geom name="middle_FP_MCP_pulley" size="0.022 0.004" quat="0.707107 -0.707107 0 0" type="cylinder" contype="0" conaffinity="0" group="3" mass="0" material="pulley" />
          <geom name="middle_ED_MCP_pulley" size="0.018 0.004" quat="0.707107 -0.707107 0 0" type="cylinder" contype="0" conaffinity="0" group="3" mass="0" material="pulley" />
          <site name="middle_MCP_axis" size="0.002" pos="0.0 0.0 0.0" />
          <site name="middle_FS_MCP_out" size="0.001" pos="0.03797117987716305 0.0 0.00889884816906816" />
          <site name="middle_FS_PIP_in" size="0.001" pos="0.0846430978880616 0.0 0.010041299023394606" />
          <site name="middle_FS_PIP_side" size="0.001" pos="0.09645417226978442 0.0 -0.03194954910672089" />
          <site name="middle_IOr_MCP_out" size="0.001" pos="0.017525159943306026 0.0175 0.004107160693416074" />
          <site name="middle_IOr_PIP_in" size="0.001" pos="0.09372384542369341 0.0175 0.004338062061441486" />
          <site name="middle_IOr_PIP_side" size="0.001" pos="0.11492326000937053 0.0175 0.018793852415718168" />
          <site name="middle_IOu_MCP_out" size="0.001" pos="0.017525159943306026 -0.0175 0.004107160693416074" />
          <site name="middle_IOu_PIP_in" size="0.001" pos="0.09372384542369341 -0.0175 0.004338062061441486" />
          <site name="middle_IOu_PIP_side" size="0.001" pos="0.11492326000937053 -0.0175 0.018793852415718168" />
          <site name="middle_FP_MCP_out" size="0.001" pos="0.032129459896061044 0.0 0.007529794604596135" />
          <site name="middle_FP_PIP_in" size="0.001" pos="0.07912786041634498 0.0 0.012403957617134512" />
          <site name="middle_FP_PIP_side" size="0.001" pos="0.09371801112317907 0.0 -0.03946709007300816" />
          <site name="middle_ED_MCP_out" size="0.001" pos="0.02680949274876176 0.0 0.003201733679444665" />
          <site name="middle_ED_PIP_in" size="0.001" pos="0.09648939108080434 0.0 0.003502551308407856" />
          <site name="middle_ED_PIP_side" size="0.001" pos="0.11360579841728007 0.0 0.015174156440450847" />
          <site name="middle_ED_T1_origin" size="0.0012" pos="0.11509985714285716 0.0 0.005967" />
          <site name="middle_ED_T2_origin" size="0.0012" pos="0.09924085714285716 0.0 0.01395" />
          <site name="middle_ED_T3_origin" size="0.0012" pos="0.11762485714285716 0.0 -0.005854" />
          <site name="middle_ED_T4_origin" size="0.0012" pos="0.10312185714285715 0.0 -0.01229" />
          <body name="middle_middle" pos="0.10808285714285716 0.0 0.0">
            <inertial pos="0.039747902097902105 0.0 0.0" mass="0.07132867132867134" diaginertia="3.7563954209978994e-08 3.7563954209978996e-05 3.7563954209978996e-05" />
            <joint name="middle_PIP" solreflimit="0.002" range="-0.6981317007977318 2.0943951023931953" damping="0.1" axis="0 1 0" limited="true" />
            <geom name="middle_middle_bone" size="0.0072 0.0357479" pos="0.0397479 0 0" quat="0.707107 0 -0.707107 0" type="capsule" contype="0" conaffinity="0" mass="0" material="bone" />
            <geom name="middle_FS_PIP_pulley" size="0.017 0.004" quat="0.707107 -0.707107 0 0" type="cylinder" contype="0" conaffinity="0" group="3" mass="0" material="pulley" />
            <geom name="middle_IOr_PIP_pulley" size="0.01 0.004" pos="0 0.0175 0" quat="0.707107 -0.707107 0 0" type="cylinder" contype="0" conaffinity="0" group="3" mass="0" material="pulley" />
            <geom name="middle_IOu_PIP_pulley" size="0.01 0.004" pos="0 -0.0175 0" quat="0.707107 -0.707107 0 0" type="cylinder" contype="0" conaffinity="0" group="3" mass="0" material="pulley" />
            <geom name="middle_FP_PIP_pulley" size="0.021 0.004" quat="0.707107 -0.707107 0 0" type="cylinder" contype="0" conaffinity="0" group="3" mass="0" material="pulley" />
            <geom name="middle_ED_PIP_pulley" size="0.008074 0.004" quat="0.707107 -0.707107 0 0" type="cylinder" contype="0" conaffinity="0" group="3" mass="0" material="pulley" />
            <site name="middle_PIP_axis" size="0.002" pos="0.0 0.0 0.0" />
            <site name="middle_FS_PIP_out" size="0.001" pos="0.02343975925479557 0.0 0.010041299023394606" />
            <site name="middle_FS_insertion" size="0.0015" pos="0.022 0.0 -0.004" />
            <site name="middle_IOr_PIP_out" size="0.001" pos="0.014359011719163754 0.0175 0.004338062061441486" />
            <site name="middle_IOr_insertion" size="0.0015" pos="0.022 0.0175 0.004" />
            <site name="middle_IOu_PIP_out" size="0.001" pos="0.014359011719163754 -0.0175 0.004338062061441486" />
            <site name="middle_IOu_insertion" size="0.0015" pos="0.022 -0.0175 0.004" />
            <site name="middle_FP_PIP_out" size="0.001" pos="0.028954996726512174 0.0 0.012403957617134512" />
            <site name="middle_FP_DIP_in" size="0.001" pos="0.06344909321700645 0.0 0.008154941248282036" />
            <site name="middle_FP_DIP_side" size="0.001" pos="0.06982988363919451 0.0 -0.021967475498866733" />
            <site name="middle_ED_PIP_out" size="0.001" pos="0.011593466062052816 0.0 0.003502551308407856" />
            <site name="middle_ED_insertion" size="0.0015" pos="0.012 0.0 0.004" />
            <body name="middle_distal" pos="0.07949580419580421 0.0 0.0">
              <inertial pos="0.0238880412371134 0.0 0.0" mass="0.027835051546391754" diaginertia="5.2945841518703855e-09 5.2945841518703855e-06 5.2945841518703855e-06" />
              <joint name="middle_DIP" solreflimit="0.002" range="-0.08726646259971647 1.7453292519943295" damping="0.05" axis="0 1 0" limited="true" />
              <geom name="middle_distal_bone" size="0.0064 0.019888" pos="0.023888 0 0" quat="0.707107 0 -0.707107 0" type="capsule" contype="0" conaffinity="0" mass="0" material="bone" />
              <geom name="middle_fingertip_pad" size="0.0064" pos="0.0437761 0 0" contype="0" conaffinity="0" mass="0" material="bone" />
              <geom name="middle_FP_DIP_pulley" size="0.012 0.004" quat="0.707107 -0.707107 0 0" type="cylinder" contype="0" conaffinity="0" group="3" mass="0" material="pulley" />
              <site name="middle_DIP_axis" size="0.002" pos="0.0 0.0 0.0" />
              <site name="middle_fingertip" size="0.003" pos="0.0477760824742268 0.0 0.0" />
              <site name="middle_FP_DIP_out" size="0.001" pos="0.016046710978797753 0.0 0.008154941248282036" />
              <site name="middle_FP_insertion" size="0.0015" pos="0.02 0.0 -0.004" />
              <site name="middle_ED_T1_insertion" size="0.0012" pos="-0.005401 0.0 -0.010012" />
              <site name="middle_ED_T2_insertion" size="0.0012" pos="0.00982 0.0 0.009333" />
              <site name="middle_ED_T3_insertion" size="0.0012" pos="0.000296 0.0 0.004171" />
              <site name="middle_ED_T4_insertion" size="0.0012" pos="-0.005381 0.0 0.002056" />
            </body>
          </body>
        </body>
      </body>
      <body name="ring_base" pos="0 -0.094 0">
        <geom name="ring_metacarpal" size="0.0088 0.029" pos="-0.041 0 0" quat="0.707107 0 -0.707107 0" type="capsule" contype="0" conaffinity="0" material="bone" />
        <site name="ring_FS_origin" size="0.0015" pos="-0.065 0.0 0.00889884816906816" />
        <site name="ring_FS_MCP_in" size="0.001" pos="-0.03797117987716305 0.0 0.00889884816906816" />
        <site name="ring_FS_MCP_side" size="0.001" pos="-0.009029705238680375 0.0 -0.05121000315663481" />
        <site name="ring_IOr_origin" size="0.0015" pos="-0.065 0.0175 0.004107160693416074" />
        <site name="ring_IOr_MCP_in" size="0.001" pos="-0.017525159943306026 0.0175 0.004107160693416074" />
        <site name="ring_IOr_MCP_side" size="0.001" pos="-0.004167556264006327 0.0175 -0.023635386072292992" />
        <site name="ring_IOu_origin" size="0.0015" pos="-0.065 -0.0175 0.004107160693416074" />
        <site name="ring_IOu_MCP_in" size="0.001" pos="-0.017525159943306026 -0.0175 0.004107160693416074" />
        <site name="ring_IOu_MCP_side" size="0.001" pos="-0.004167556264006327 -0.0175 -0.023635386072292992" />
        <site name="ring_FP_origin" size="0.0015" pos="-0.065 0.0 0.007529794604596135" />
        <site name="ring_FP_MCP_in" size="0.001" pos="-0.032129459896061044 0.0 0.007529794604596135" />
        <site name="ring_FP_MCP_side" size="0.001" pos="-0.007640519817344933 0.0 -0.04333154113253715" />
        <site name="ring_ED_origin" size="0.0015" pos="-0.065 0.0 0.003201733679444665" />
        <site name="ring_ED_MCP_in" size="0.001" pos="-0.02680949274876176 0.0 0.003201733679444665" />
        <site name="ring_ED_MCP_side" size="0.001" pos="0.006251334396009494 0.0 0.035453079108439485" />
        <body name="ring_proximal">
          <inertial pos="0.049571836734693876 0.0 0.0" mass="0.1493877551020408" diaginertia="1.223668463937305e-07 0.0001223668463937305 0.0001223668463937305" />
          <joint name="ring_MCP" solreflimit="0.002" range="-0.7853981633974483 1.4835298641951802" damping="0.1" axis="0 1 0" limited="true" />
          <joint name="ring_MCP_abd" solreflimit="0.002" range="-0.3490658503988659 0.3490658503988659" damping="0.1" limited="true" />
          <geom name="ring_proximal_bone" size="0.008 0.0455718" pos="0.0495718 0 0" quat="0.707107 0 -0.707107 0" type="capsule" contype="0" conaffinity="0" mass="0" material="bone" />
          <geom name="ring_FS_MCP_pulley" size="0.026 0.004" quat="0.707107 -0.707107 0 0" type="cylinder" contype="0" conaffinity="0" group="3" mass="0" material="pulley" />
          <geom name="ring_IOr_MCP_pulley" size="0.012 0.004" pos="0 0.0175 0" quat="0.707107 -0.707107 0 0" type="cylinder" contype="0" conaffinity="0" group="3" mass="0" material="pulley" />
          <geom name="ring_IOu_MCP_pulley" size="0.012 0.004" pos="0 -0.0175 0" quat="0.707107 -0.707107 0 0" type="cylinder" contype="0" conaffinity="0" group="3" mass="0" material="pulley" />
          <geom name="ring_FP_MCP_pulley" size="0.022 0.004" quat="0.707107 -0.707107 0 0" type="cylinder" contype="0" conaffinity="0" group="3" mass="0" material="pulley" />
          <geom name="ring_ED_MCP_pulley" size="0.018 0.004" quat="0.707107 -0.707107 0 0" type="cylinder" contype="0" conaffinity="0" group="3" mass="0" material="pulley" />
          <site name="ring_MCP_axis" size="0.002" pos="0.0 0.0 0.0" />
          <site name="ring_FS_MCP_out" size="0.001" pos="0.03797117987716305 0.0 0.00889884816906816" />
          <site name="ring_FS_PIP_in" size="0.001" pos="0.07570391421459219 0.0 0.010041299023394606" />
          <site name="ring_FS_PIP_side" size="0.001" pos="0.08751498859631501 0.0 -0.03194954910672089" />
          <site name="ring_IOr_MCP_out" size="0.001" pos="0.017525159943306026 0.0175 0.004107160693416074" />
          <site name="ring_IOr_PIP_in" size="0.001" pos="0.084784661750224 0.0175 0.004338062061441486" />
          <site name="ring_IOr_PIP_side" size="0.001" pos="0.10598407633590112 0.0175 0.018793852415718168" />
          <site name="ring_IOu_MCP_out" size="0.001" pos="0.017525159943306026 -0.0175 0.004107160693416074" />
          <site name="ring_IOu_PIP_in" size="0.001" pos="0.084784661750224 -0.0175 0.004338062061441486" />
          <site name="ring_IOu_PIP_side" size="0.001" pos="0.10598407633590112 -0.0175 0.018793852415718168" />
          <site name="ring_FP_MCP_out" size="0.001" pos="0.032129459896061044 0.0 0.007529794604596135" />
          <site name="ring_FP_PIP_in" size="0.001" pos="0.07018867674287557 0.0 0.012403957617134512" />
          <site name="ring_FP_PIP_side" size="0.001" pos="0.08477882744970966 0.0 -0.03946709007300816" />
          <site name="ring_ED_MCP_out" size="0.001" pos="0.02680949274876176 0.0 0.003201733679444665" />
          <site name="ring_ED_PIP_in" size="0.001" pos="0.08755020740733493 0.0 0.003502551308407856" />
          <site name="ring_ED_PIP_side" size="0.001" pos="0.10466661474381066 0.0 0.015174156440450847" />
          <site name="ring_ED_T1_origin" size="0.0012" pos="0.10616067346938775 0.0 0.005967" />
          <site name="ring_ED_T2_origin" size="0.0012" pos="0.09030167346938775 0.0 0.01395" />
          <site name="ring_ED_T3_origin" size="0.0012" pos="0.10868567346938775 0.0 -0.005854" />
          <site name="ring_ED_T4_origin" size="0.0012" pos="0.09418267346938775 0.0 -0.01229" />
          <body name="ring_middle" pos="0.09914367346938775 0.0 0.0">
            <inertial pos="0.03857884615384616 0.0 0.0" mass="0.06923076923076923" diaginertia="3.4346016243741473e-08 3.434601624374147e-05 3.434601624374147e-05" />
            <joint name="ring_PIP" solreflimit="0.002" range="-0.6981317007977318 2.0943951023931953" damping="0.1" axis="0 1 0" limited="true" />
            <geom name="ring_middle_bone" size="0.0072 0.0345788" pos="0.0385788 0 0" quat="0.707107 0 -0.707107 0" type="capsule" contype="0" conaffinity="0" mass="0" material="bone" />
            <geom name="ring_FS_PIP_pulley" size="0.017 0.004" quat="0.707107 -0.707107 0 0" type="cylinder" contype="0" conaffinity="0" group="3" mass="0" material="pulley" />
            <geom name="ring_IOr_PIP_pulley" size="0.01 0.004" pos="0 0.0175 0" quat="0.707107 -0.707107 0 0" type="cylinder" contype="0" conaffinity="0" group="3" mass="0" material="pulley" />
            <geom name="ring_IOu_PIP_pulley" size="0.01 0.004" pos="0 -0.0175 0" quat="0.707107 -0.707107 0 0" type="cylinder" contype="0" conaffinity="0" group="3" mass="0" material="pulley" />
            <geom name="ring_FP_PIP_pulley" size="0.021 0.004" quat="0.707107 -0.707107 0 0" type="cylinder" contype="0" conaffinity="0" group="3" mass="0" material="pulley" />
            <geom name="ring_ED_PIP_pulley" size="0.008074 0.004" quat="0.707107 -0.707107 0 0" type="cylinder" contype="0" conaffinity="0" group="3" mass="0" material="pulley" />
            <site name="ring_PIP_axis" size="0.002" pos="0.0 0.0 0.0" />
            <site name="ring_FS_PIP_out" size="0.001" pos="0.02343975925479557 0.0 0.010041299023394606" />
            <site name="ring_FS_insertion" size="0.0015" pos="0.022 0.0 -0.004" />
            <site name="ring_IOr_PIP_out" size="0.001" pos="0.014359011719163754 0.0175 0.004338062061441486" />
            <site name="ring_IOr_insertion" size="0.0015" pos="0.022 0.0175 0.004" />
            <site name="ring_IOu_PIP_out" size="0.001" pos="0.014359011719163754 -0.0175 0.004338062061441486" />
            <site name="ring_IOu_insertion" size="0.0015" pos="0.022 -0.0175 0.004" />
            <site name="ring_FP_PIP_out" size="0.001" pos="0.028954996726512174 0.0 0.012403957617134512" />
            <site name="ring_FP_DIP_in" size="0.001" pos="0.06111098132889456 0.0 0.008154941248282036" />
            <site name="ring_FP_DIP_side" size="0.001" pos="0.06749177175108262 0.0 -0.021967475498866733" />
            <site name="ring_ED_PIP_out" size="0.001" pos="0.011593466062052816 0.0 0.003502551308407856" />
            <site name="ring_ED_insertion" size="0.0015" pos="0.012 0.0 0.004" />
            <body name="ring_distal" pos="0.07715769230769232 0.0 0.0">
              <inertial pos="0.023666855670103088 0.0 0.0" mass="0.027577319587628865" diaginertia="5.148869942621606e-09 5.1488699426216065e-06 5.1488699426216065e-06" />
              <joint name="ring_DIP" solreflimit="0.002" range="-0.08726646259971647 1.7453292519943295" damping="0.05" axis="0 1 0" limited="true" />
              <geom name="ring_distal_bone" size="0.0064 0.0196669" pos="0.0236669 0 0" quat="0.707107 0 -0.707107 0" type="capsule" contype="0" conaffinity="0" mass="0" material="bone" />
              <geom name="ring_fingertip_pad" size="0.0064" pos="0.0433337 0 0" contype="0" conaffinity="0" mass="0" material="bone" />
              <geom name="ring_FP_DIP_pulley" size="0.012 0.004" quat="0.707107 -0.707107 0 0" type="cylinder" contype="0" conaffinity="0" group="3" mass="0" material="pulley" />
              <site name="ring_DIP_axis" size="0.002" pos="0.0 0.0 0.0" />
              <site name="ring_fingertip" size="0.003" pos="0.047333711340206176 0.0 0.0" />
              <site name="ring_FP_DIP_out" size="0.001" pos="0.016046710978797753 0.0 0.008154941248282036" />
              <site name="ring_FP_insertion" size="0.0015" pos="0.02 0.0 -0.004" />
              <site name="ring_ED_T1_insertion" size="0.0012" pos="-0.005401 0.0 -0.010012" />
              <site name="ring_ED_T2_insertion" size="0.0012" pos="0.00982 0.0 0.009333" />
              <site name="ring_ED_T3_insertion" size="0.0012" pos="0.000296 0.0 0.004171" />
              <site name="ring_ED_T4_insertion" size="0.0012" pos="-0.005381 0.0 0.002056" />
            </body>
          </body>
        </body>
      </body>
      <body name="little_base" pos="0 -0.141 0">
        <geom name="little_metacarpal" size="0.0088 0.029" pos="-0.041 0 0" quat="0.707107 0 -0.707107 0" type="capsule" contype="0" conaffinity="0" material="bone" />
        <site name="little_FS_origin" size="0.0015" pos="-0.065 0.0 0.00889884816906816" />
        <site name="little_FS_MCP_in" size="0.001" pos="-0.03797117987716305 0.0 0.00889884816906816" />
        <site name="little_FS_MCP_side" size="0.001" pos="-0.009029705238680375 0.0 -0.05121000315663481" />
        <site name="little_IOr_origin" size="0.0015" pos="-0.065 0.0175 0.004107160693416074" />
        <site name="little_IOr_MCP_in" size="0.001" pos="-0.017525159943306026 0.0175 0.004107160693416074" />
        <site name="little_IOr_MCP_side" size="0.001" pos="-0.004167556264006327 0.0175 -0.023635386072292992" />
        <site name="little_IOu_origin" size="0.0015" pos="-0.065 -0.0175 0.004107160693416074" />
        <site name="little_IOu_MCP_in" size="0.001" pos="-0.017525159943306026 -0.0175 0.004107160693416074" />
        <site name="little_IOu_MCP_side" size="0.001" pos="-0.004167556264006327 -0.0175 -0.023635386072292992" />
        <site name="little_FP_origin" size="0.0015" pos="-0.065 0.0 0.007529794604596135" />
        <site name="little_FP_MCP_in" size="0.001" pos="-0.032129459896061044 0.0 0.007529794604596135" />
        <site name="little_FP_MCP_side" size="0.001" pos="-0.007640519817344933 0.0 -0.04333154113253715" />
        <site name="little_ED_origin" size="0.0015" pos="-0.065 0.0 0.003201733679444665" />
        <site name="little_ED_MCP_in" size="0.001" pos="-0.02680949274876176 0.0 0.003201733679444665" />
        <site name="little_ED_MCP_side" size="0.001" pos="0.006251334396009494 0.0 0.035453079108439485" />
        <body name="little_proximal">
          <inertial pos="0.041445306122448976 0.0 0.0" mass="0.12489795918367347" diaginertia="7.15129660234766e-08 7.15129660234766e-05 7.15129660234766e-05" />
          <joint name="little_MCP" solreflimit="0.002" range="-0.7853981633974483 1.4835298641951802" damping="0.1" axis="0 1 0" limited="true" />
          <joint name="little_MCP_abd" solreflimit="0.002" range="-0.3490658503988659 0.3490658503988659" damping="0.1" limited="true" />
          <geom name="little_proximal_bone" size="0.008 0.0374453" pos="0.0414453 0 0" quat="0.707107 0 -0.707107 0" type="capsule" contype="0" conaffinity="0" mass="0" material="bone" />
          <geom name="little_FS_MCP_pulley" size="0.026 0.004" quat="0.707107 -0.707107 0 0" type="cylinder" contype="0" conaffinity="0" group="3" mass="0" material="pulley" />
          <geom name="little_IOr_MCP_pulley" size="0.012 0.004" pos="0 0.0175 0" quat="0.707107 -0.707107 0 0" type="cylinder" contype="0" conaffinity="0" group="3" mass="0" material="pulley" />
          <geom name="little_IOu_MCP_pulley" size="0.012 0.004" pos="0 -0.0175 0" quat="0.707107 -0.707107 0 0" type="cylinder" contype="0" conaffinity="0" group="3" mass="0" material="pulley" />
          <geom name="little_FP_MCP_pulley" size="0.022 0.004" quat="0.707107 -0.707107 0 0" type="cylinder" contype="0" conaffinity="0" group="3" mass="0" material="pulley" />
          <geom name="little_ED_MCP_pulley" size="0.018 0.004" quat="0.707107 -0.707107 0 0" type="cylinder" contype="0" conaffinity="0" group="3" mass="0" material="pulley" />
          <site name="little_MCP_axis" size="0.002" pos="0.0 0.0 0.0" />
          <site name="little_FS_MCP_out" size="0.001" pos="0.03797117987716305 0.0 0.00889884816906816" />
          <site name="little_FS_PIP_in" size="0.001" pos="0.05945085299010238 0.0 0.010041299023394606" />
          <site name="little_FS_PIP_side" size="0.001" pos="0.07126192737182521 0.0 -0.03194954910672089" />
          <site name="little_IOr_MCP_out" size="0.001" pos="0.017525159943306026 0.0175 0.004107160693416074" />
          <site name="little_IOr_PIP_in" size="0.001" pos="0.0685316005257342 0.0175 0.004338062061441486" />
          <site name="little_IOr_PIP_side" size="0.001" pos="0.08973101511141132 0.0175 0.018793852415718168" />
          <site name="little_IOu_MCP_out" size="0.001" pos="0.017525159943306026 -0.0175 0.004107160693416074" />
          <site name="little_IOu_PIP_in" size="0.001" pos="0.0685316005257342 -0.0175 0.004338062061441486" />
          <site name="little_IOu_PIP_side" size="0.001" pos="0.08973101511141132 -0.0175 0.018793852415718168" />
          <site name="little_FP_MCP_out" size="0.001" pos="0.032129459896061044 0.0 0.007529794604596135" />
          <site name="little_FP_PIP_in" size="0.001" pos="0.05393561551838578 0.0 0.012403957617134512" />
          <site name="little_FP_PIP_side" size="0.001" pos="0.06852576622521986 0.0 -0.03946709007300816" />
          <site name="little_ED_MCP_out" size="0.001" pos="0.02680949274876176 0.0 0.003201733679444665" />
          <site name="little_ED_PIP_in" size="0.001" pos="0.07129714618284513 0.0 0.003502551308407856" />
          <site name="little_ED_PIP_side" size="0.001" pos="0.08841355351932086 0.0 0.015174156440450847" />
          <site name="little_ED_T1_origin" size="0.0012" pos="0.08990761224489795 0.0 0.005967" />
          <site name="little_ED_T2_origin" size="0.0012" pos="0.07404861224489795 0.0 0.01395" />
          <site name="little_ED_T3_origin" size="0.0012" pos="0.09243261224489795 0.0 -0.005854" />
          <site name="little_ED_T4_origin" size="0.0012" pos="0.07792961224489794 0.0 -0.01229" />
          <body name="little_middle" pos="0.08289061224489795 0.0 0.0">
            <inertial pos="0.027355909090909097 0.0 0.0" mass="0.0490909090909091" diaginertia="1.2245657926746817e-08 1.2245657926746816e-05 1.2245657926746816e-05" />
            <joint name="little_PIP" solreflimit="0.002" range="-0.6981317007977318 2.0943951023931953" damping="0.1" axis="0 1 0" limited="true" />
            <geom name="little_middle_bone" size="0.0072 0.0233559" pos="0.0273559 0 0" quat="0.707107 0 -0.707107 0" type="capsule" contype="0" conaffinity="0" mass="0" material="bone" />
            <geom name="little_FS_PIP_pulley" size="0.017 0.004" quat="0.707107 -0.707107 0 0" type="cylinder" contype="0" conaffinity="0" group="3" mass="0" material="pulley" />
            <geom name="little_IOr_PIP_pulley" size="0.01 0.004" pos="0 0.0175 0" quat="0.707107 -0.707107 0 0" type="cylinder" contype="0" conaffinity="0" group="3" mass="0" material="pulley" />
            <geom name="little_IOu_PIP_pulley" size="0.01 0.004" pos="0 -0.0175 0" quat="0.707107 -0.707107 0 0" type="cylinder" contype="0" conaffinity="0" group="3" mass="0" material="pulley" />
            <geom name="little_FP_PIP_pulley" size="0.021 0.004" quat="0.707107 -0.707107 0 0" type="cylinder" contype="0" conaffinity="0" group="3" mass="0" material="pulley" />
            <geom name="little_ED_PIP_pulley" size="0.008074 0.004" quat="0.707107 -0.707107 0 0" type="cylinder" contype="0" conaffinity="0" group="3" mass="0" material="pulley" />
            <site name="little_PIP_axis" size="0.002" pos="0.0 0.0 0.0" />
            <site name="little_FS_PIP_out" size="0.001" pos="0.02343975925479557 0.0 0.010041299023394606" />
            <site name="little_FS_insertion" size="0.0015" pos="0.022 0.0 -0.004" />
            <site name="little_IOr_PIP_out" size="0.001" pos="0.014359011719163754 0.0175 0.004338062061441486" />
            <site name="little_IOr_insertion" size="0.0015" pos="0.022 0.0175 0.004" />
            <site name="little_IOu_PIP_out" size="0.001" pos="0.014359011719163754 -0.0175 0.004338062061441486" />
            <site name="little_IOu_insertion" size="0.0015" pos="0.022 -0.0175 0.004" />
            <site name="little_FP_PIP_out" size="0.001" pos="0.028954996726512174 0.0 0.012403957617134512" />
            <site name="little_FP_DIP_in" size="0.001" pos="0.03866510720302044 0.0 0.008154941248282036" />
            <site name="little_FP_DIP_side" size="0.001" pos="0.045045897625208504 0.0 -0.021967475498866733" />
            <site name="little_ED_PIP_out" size="0.001" pos="0.011593466062052816 0.0 0.003502551308407856" />
            <site name="little_ED_insertion" size="0.0015" pos="0.012 0.0 0.004" />
            <body name="little_distal" pos="0.054711818181818195 0.0 0.0">
              <inertial pos="0.02057025773195876 0.0 0.0" mass="0.02396907216494845" diaginertia="3.380721803591619e-09 3.380721803591619e-06 3.380721803591619e-06" />
              <joint name="little_DIP" solreflimit="0.002" range="-0.08726646259971647 1.7453292519943295" damping="0.05" axis="0 1 0" limited="true" />
              <geom name="little_distal_bone" size="0.0064 0.0165703" pos="0.0205703 0 0" quat="0.707107 0 -0.707107 0" type="capsule" contype="0" conaffinity="0" mass="0" material="bone" />
              <geom name="little_fingertip_pad" size="0.0064" pos="0.0371405 0 0" contype="0" conaffinity="0" mass="0" material="bone" />
              <geom name="little_FP_DIP_pulley" size="0.012 0.004" quat="0.707107 -0.707107 0 0" type="cylinder" contype="0" conaffinity="0" group="3" mass="0" material="pulley" />
              <site name="little_DIP_axis" size="0.002" pos="0.0 0.0 0.0" />
              <site name="little_fingertip" size="0.003" pos="0.04114051546391752 0.0 0.0" />
              <site name="little_FP_DIP_out" size="0.001" pos="0.016046710978797753 0.0 0.008154941248282036" />
              <site name="little_FP_insertion" size="0.0015" pos="0.02 0.0 -0.004" />
              <site name="little_ED_T1_insertion" size="0.0012" pos="-0.005401 0.0 -0.010012" />
              <site name="little_ED_T2_insertion" size="0.0012" pos="0.00982 0.0 0.009333" />
              <site name="little_ED_T3_insertion" size="0.0012" pos="0.000296 0.0 0.004171" />
              <site name="little_ED_T4_insertion" size="0.0012" pos="-0.005381 0.0 0.002056" />
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <tendon>
    <spatial name="index_FS" width="0.0012" rgba="0.2 0.7 0.3 1" springlength="0.263939">
      <site site="index_FS_origin" />
      <site site="index_FS_MCP_in" />
      <geom geom="index_FS_MCP_pulley" sidesite="index_FS_MCP_side" />
      <site site="index_FS_MCP_out" />
      <site site="index_FS_PIP_in" />
      <geom geom="index_FS_PIP_pulley" sidesite="index_FS_PIP_side" />
      <site site="index_FS_PIP_out" />
      <site site="index_FS_insertion" />
    </spatial>
    <spatial name="index_IOr" width="0.0012" rgba="0.95 0.8 0.1 1" springlength="0.203748">
      <site site="index_IOr_origin" />
      <site site="index_IOr_MCP_in" />
      <geom geom="index_IOr_MCP_pulley" sidesite="index_IOr_MCP_side" />
      <site site="index_IOr_MCP_out" />
      <site site="index_IOr_PIP_in" />
      <geom geom="index_IOr_PIP_pulley" sidesite="index_IOr_PIP_side" />
      <site site="index_IOr_PIP_out" />
      <site site="index_IOr_insertion" />
    </spatial>
    <spatial name="index_IOu" width="0.0012" rgba="0.8 0.55 0.05 1" springlength="0.203748">
      <site site="index_IOu_origin" />
      <site site="index_IOu_MCP_in" />
      <geom geom="index_IOu_MCP_pulley" sidesite="index_IOu_MCP_side" />
      <site site="index_IOu_MCP_out" />
      <site site="index_IOu_PIP_in" />
      <geom geom="index_IOu_PIP_pulley" sidesite="index_IOu_PIP_side" />
      <site site="index_IOu_PIP_out" />
      <site site="index_IOu_insertion" />
    </spatial>
    <spatial name="index_FP" width="0.0012" rgba="0.85 0.2 0.2 1" springlength="0.348369">
      <site site="index_FP_origin" />
      <site site="index_FP_MCP_in" />
      <geom geom="index_FP_MCP_pulley" sidesite="index_FP_MCP_side" />
      <site site="index_FP_MCP_out" />
      <site site="index_FP_PIP_in" />
      <geom geom="index_FP_PIP_pulley" sidesite="index_FP_PIP_side" />
      <site site="index_FP_PIP_out" />
      <site site="index_FP_DIP_in" />
      <geom geom="index_FP_DIP_pulley" sidesite="index_FP_DIP_side" />
      <site site="index_FP_DIP_out" />
      <site site="index_FP_insertion" />
    </spatial>
    <spatial name="index_ED" width="0.0012" rgba="0.15 0.35 0.85 1" springlength="0.456196">
      <site site="index_ED_origin" />
      <site site="index_ED_MCP_in" />
      <geom geom="index_ED_MCP_pulley" sidesite="index_ED_MCP_side" />
      <site site="index_ED_MCP_out" />
      <site site="index_ED_PIP_in" />
      <geom geom="index_ED_PIP_pulley" sidesite="index_ED_PIP_side" />
      <site site="index_ED_PIP_out" />
      <site site="index_ED_insertion" />
      <pulley divisor="1" />
      <site site="index_ED_T1_origin" />
      <site site="index_ED_T1_insertion" />
      <pulley divisor="1" />
      <site site="index_ED_T2_origin" />
      <site site="index_ED_T2_insertion" />
      <pulley divisor="1" />
      <site site="index_ED_T3_origin" />
      <site site="index_ED_T3_insertion" />
      <pulley divisor="1" />
      <site site="index_ED_T4_origin" />
      <site site="index_ED_T4_insertion" />
    </spatial>
    <spatial name="middle_FS" width="0.0012" rgba="0.2 0.7 0.3 1" springlength="0.272469">
      <site site="middle_FS_origin" />
      <site site="middle_FS_MCP_in" />
      <geom geom="middle_FS_MCP_pulley" sidesite="middle_FS_MCP_side" />
      <site site="middle_FS_MCP_out" />
      <site site="middle_FS_PIP_in" />
      <geom geom="middle_FS_PIP_pulley" sidesite="middle_FS_PIP_side" />
      <site site="middle_FS_PIP_out" />
      <site site="middle_FS_insertion" />
    </spatial>
    <spatial name="middle_IOr" width="0.0012" rgba="0.95 0.8 0.1 1" springlength="0.212281">
      <site site="middle_IOr_origin" />
      <site site="middle_IOr_MCP_in" />
      <geom geom="middle_IOr_MCP_pulley" sidesite="middle_IOr_MCP_side" />
      <site site="middle_IOr_MCP_out" />
      <site site="middle_IOr_PIP_in" />
      <geom geom="middle_IOr_PIP_pulley" sidesite="middle_IOr_PIP_side" />
      <site site="middle_IOr_PIP_out" />
      <site site="middle_IOr_insertion" />
    </spatial>
    <spatial name="middle_IOu" width="0.0012" rgba="0.8 0.55 0.05 1" springlength="0.212281">
      <site site="middle_IOu_origin" />
      <site site="middle_IOu_MCP_in" />
      <geom geom="middle_IOu_MCP_pulley" sidesite="middle_IOu_MCP_side" />
      <site site="middle_IOu_MCP_out" />
      <site site="middle_IOu_PIP_in" />
      <geom geom="middle_IOu_PIP_pulley" sidesite="middle_IOu_PIP_side" />
      <site site="middle_IOu_PIP_out" />
      <site site="middle_IOu_insertion" />
    </spatial>
    <spatial name="middle_FP" width="0.0012" rgba="0.85 0.2 0.2 1" springlength="0.369324">
      <site site="middle_FP_origin" />
      <site site="middle_FP_MCP_in" />
      <geom geom="middle_FP_MCP_pulley" sidesite="middle_FP_MCP_side" />
      <site site="middle_FP_MCP_out" />
      <site site="middle_FP_PIP_in" />
      <geom geom="middle_FP_PIP_pulley" sidesite="middle_FP_PIP_side" />
      <site site="middle_FP_PIP_out" />
      <site site="middle_FP_DIP_in" />
      <geom geom="middle_FP_DIP_pulley" sidesite="middle_FP_DIP_side" />
      <site site="middle_FP_DIP_out" />
      <site site="middle_FP_insertion" />
    </spatial>
    <spatial name="middle_ED" width="0.0012" rgba="0.15 0.35 0.85 1" springlength="0.514403">
      <site site="middle_ED_origin" />
      <site site="middle_ED_MCP_in" />
      <geom geom="middle_ED_MCP_pulley" sidesite="middle_ED_MCP_side" />
      <site site="middle_ED_MCP_out" />
      <site site="middle_ED_PIP_in" />
      <geom geom="middle_ED_PIP_pulley" sidesite="middle_ED_PIP_side" />
      <site site="middle_ED_PIP_out" />
      <site site="middle_ED_insertion" />
      <pulley divisor="1" />
      <site site="middle_ED_T1_origin" />
      <site site="middle_ED_T1_insertion" />
      <pulley divisor="1" />
      <site site="middle_ED_T2_origin" />
      <site site="middle_ED_T2_insertion" />
      <pulley divisor="1" />
      <site site="middle_ED_T3_origin" />
      <site site="middle_ED_T3_insertion" />
      <pulley divisor="1" />
      <site site="middle_ED_T4_origin" />
      <site site="middle_ED_T4_insertion" />
    </spatial>
    <spatial name="ring_FS" width="0.0012" rgba="0.2 0.7 0.3 1" springlength="0.263533">
      <site site="ring_FS_origin" />
      <site site="ring_FS_MCP_in" />
      <geom geom="ring_FS_MCP_pulley" sidesite="ring_FS_MCP_side" />
      <site site="ring_FS_MCP_out" />
      <site site="ring_FS_PIP_in" />
      <geom geom="ring_FS_PIP_pulley" sidesite="ring_FS_PIP_side" />
      <site site="ring_FS_PIP_out" />
      <site site="ring_FS_insertion" />
    </spatial>
    <spatial name="ring_IOr" width="0.0012" rgba="0.95 0.8 0.1 1" springlength="0.203342">
      <site site="ring_IOr_origin" />
      <site site="ring_IOr_MCP_in" />
      <geom geom="ring_IOr_MCP_pulley" sidesite="ring_IOr_MCP_side" />
      <site site="ring_IOr_MCP_out" />
      <site site="ring_IOr_PIP_in" />
      <geom geom="ring_IOr_PIP_pulley" sidesite="ring_IOr_PIP_side" />
      <site site="ring_IOr_PIP_out" />
      <site site="ring_IOr_insertion" />
    </spatial>
    <spatial name="ring_IOu" width="0.0012" rgba="0.8 0.55 0.05 1" springlength="0.203342">
      <site site="ring_IOu_origin" />
      <site site="ring_IOu_MCP_in" />
      <geom geom="ring_IOu_MCP_pulley" sidesite="ring_IOu_MCP_side" />
      <site site="ring_IOu_MCP_out" />
      <site site="ring_IOu_PIP_in" />
      <geom geom="ring_IOu_PIP_pulley" sidesite="ring_IOu_PIP_side" />
      <site site="ring_IOu_PIP_out" />
      <site site="ring_IOu_insertion" />
    </spatial>
    <spatial name="ring_FP" width="0.0012" rgba="0.85 0.2 0.2 1" springlength="0.358124">
      <site site="ring_FP_origin" />
      <site site="ring_FP_MCP_in" />
      <geom geom="ring_FP_MCP_pulley" sidesite="ring_FP_MCP_side" />
      <site site="ring_FP_MCP_out" />
      <site site="ring_FP_PIP_in" />
      <geom geom="ring_FP_PIP_pulley" sidesite="ring_FP_PIP_side" />
      <site site="ring_FP_PIP_out" />
      <site site="ring_FP_DIP_in" />
      <geom geom="ring_FP_DIP_pulley" sidesite="ring_FP_DIP_side" />
      <site site="ring_FP_DIP_out" />
      <site site="ring_FP_insertion" />
    </spatial>
    <spatial name="ring_ED" width="0.0012" rgba="0.15 0.35 0.85 1" springlength="0.496243">
      <site site="ring_ED_origin" />
      <site site="ring_ED_MCP_in" />
      <geom geom="ring_ED_MCP_pulley" sidesite="ring_ED_MCP_side" />
      <site site="ring_ED_MCP_out" />
      <site site="ring_ED_PIP_in" />
      <geom geom="ring_ED_PIP_pulley" sidesite="ring_ED_PIP_side" />
      <site site="ring_ED_PIP_out" />
      <site site="ring_ED_insertion" />
      <pulley divisor="1" />
      <site site="ring_ED_T1_origin" />
      <site site="ring_ED_T1_insertion" />
      <pulley divisor="1" />
      <site site="ring_ED_T2_origin" />
      <site site="ring_ED_T2_insertion" />
      <pulley divisor="1" />
      <site site="ring_ED_T3_origin" />
      <site site="ring_ED_T3_insertion" />
      <pulley divisor="1" />
      <site site="ring_ED_T4_origin" />
      <site site="ring_ED_T4_insertion" />
    </spatial>
    <spatial name="little_FS" width="0.0012" rgba="0.2 0.7 0.3 1" springlength="0.247293">
      <site site="little_FS_origin" />
      <site site="little_FS_MCP_in" />
      <geom geom="little_FS_MCP_pulley" sidesite="little_FS_MCP_side" />
      <site site="little_FS_MCP_out" />
      <site site="little_FS_PIP_in" />
      <geom geom="little_FS_PIP_pulley" sidesite="little_FS_PIP_side" />
      <site site="little_FS_PIP_out" />
      <site site="little_FS_insertion" />
    </spatial>
    <spatial name="little_IOr" width="0.0012" rgba="0.95 0.8 0.1 1" springlength="0.187089">
      <site site="little_IOr_origin" />
      <site site="little_IOr_MCP_in" />
      <geom geom="little_IOr_MCP_pulley" sidesite="little_IOr_MCP_side" />
      <site site="little_IOr_MCP_out" />
      <site site="little_IOr_PIP_in" />
      <geom geom="little_IOr_PIP_pulley" sidesite="little_IOr_PIP_side" />
      <site site="little_IOr_PIP_out" />
      <site site="little_IOr_insertion" />
    </spatial>
    <spatial name="little_IOu" width="0.0012" rgba="0.8 0.55 0.05 1" springlength="0.187089">
      <site site="little_IOu_origin" />
      <site site="little_IOu_MCP_in" />
      <geom geom="little_IOu_MCP_pulley" sidesite="little_IOu_MCP_side" />
      <site site="little_IOu_MCP_out" />
      <site site="little_IOu_PIP_in" />
      <geom geom="little_IOu_PIP_pulley" sidesite="little_IOu_PIP_side" />
      <site site="little_IOu_PIP_out" />
      <site site="little_IOu_insertion" />
    </spatial>
    <spatial name="little_FP" width="0.0012" rgba="0.85 0.2 0.2 1" springlength="0.320262">
      <site site="little_FP_origin" />
      <site site="little_FP_MCP_in" />
      <geom geom="little_FP_MCP_pulley" sidesite="little_FP_MCP_side" />
      <site site="little_FP_MCP_out" />
      <site site="little_FP_PIP_in" />
      <geom geom="little_FP_PIP_pulley" sidesite="little_FP_PIP_side" />
      <site site="little_FP_PIP_out" />
      <site site="little_FP_DIP_in" />
      <geom geom="little_FP_DIP_pulley" sidesite="little_FP_DIP_side" />
      <site site="little_FP_DIP_out" />
      <site site="little_FP_insertion" />
    </spatial>
    <spatial name="little_ED" width="0.0012" rgba="0.15 0.35 0.85 1" springlength="0.392106">
      <site site="little_ED_origin" />
      <site site="little_ED_MCP_in" />
      <geom geom="little_ED_MCP_pulley" sidesite="little_ED_MCP_side" />
      <site site="little_ED_MCP_out" />
      <site site="little_ED_PIP_in" />
      <geom geom="little_ED_PIP_pulley" sidesite="little_ED_PIP_side" />
      <site site="little_ED_PIP_out" />
      <site site="little_ED_insertion" />
      <pulley divisor="1" />
      <site site="little_ED_T1_origin" />
      <site site="little_ED_T1_insertion" />
      <pulley divisor="1" />
      <site site="little_ED_T2_origin" />
      <site site="little_ED_T2_insertion" />
      <pulley divisor="1" />
      <site site="little_ED_T3_origin" />
      <site site="little_ED_T3_insertion" />
      <pulley divisor="1" />
      <site site="little_ED_T4_origin" />
      <site site="little_ED_T4_insertion" />
    </spatial>
  </tendon>
  <actuator>
    <general name="index_FS" tendon="index_FS" ctrlrange="0 40" ctrllimited="true" gear="-1" />
    <general name="index_IOr" tendon="index_IOr" ctrlrange="0 40" ctrllimited="true" gear="-1" />
    <general name="index_IOu" tendon="index_IOu" ctrlrange="0 40" ctrllimited="true" gear="-1" />
    <general name="index_FP" tendon="index_FP" ctrlrange="0 40" ctrllimited="true" gear="-1" />
    <general name="index_ED" tendon="index_ED" ctrlrange="0 40" ctrllimited="true" gear="-1" />
    <general name="middle_FS" tendon="middle_FS" ctrlrange="0 40" ctrllimited="true" gear="-1" />
    <general name="middle_IOr" tendon="middle_IOr" ctrlrange="0 40" ctrllimited="true" gear="-1" />
    <general name="middle_IOu" tendon="middle_IOu" ctrlrange="0 40" ctrllimited="true" gear="-1" />
    <general name="middle_FP" tendon="middle_FP" ctrlrange="0 40" ctrllimited="true" gear="-1" />
    <general name="middle_ED" tendon="middle_ED" ctrlrange="0 40" ctrllimited="true" gear="-1" />
    <general name="ring_FS" tendon="ring_FS" ctrlrange="0 40" ctrllimited="true" gear="-1" />
    <general name="ring_IOr" tendon="ring_IOr" ctrlrange="0 40" ctrllimited="true" gear="-1" />
    <general name="ring_IOu" tendon="ring_IOu" ctrlrange="0 40" ctrllimited="true" gear="-1" />
    <general name="ring_FP" tendon="ring_FP" ctrlrange="0 40" ctrllimited="true" gear="-1" />
    <general name="ring_ED" tendon="ring_ED" ctrlrange="0 40" ctrllimited="true" gear="-1" />
    <general name="little_FS" tendon="little_FS" ctrlrange="0 40" ctrllimited="true" gear="-1" />
    <general name="little_IOr" tendon="little_IOr" ctrlrange="0 40" ctrllimited="true" gear="-1" />
    <general name="little_IOu" tendon="little_IOu" ctrlrange="0 40" ctrllimited="true" gear="-1" />
    <general name="little_FP" tendon="little_FP" ctrlrange="0 40" ctrllimited="true" gear="-1" />
    <general name="little_ED" tendon="little_ED" ctrlrange="0 40" ctrllimited="true" gear="-1" />
  </actuator>
</mujoco>
