<mujoco model="mjx_hand">
  <compiler angle="radian"/>

  <option gravity="0 0 -9.8" iterations="4" ls_iterations="8"/>

  <visual>
    <global offwidth="1280" offheight="960"/>
  </visual>

  <asset>
    <material name="bone" rgba="0.93 0.89 0.8 1"/>
    <material name="pulley" rgba="0.6 0.6 0.6 0.25"/>
  </asset>

  <worldbody>
    <camera name="side" quat="0 0 0.707107 0.707107" pos="0.07 0.62 -0.04"/>
    <camera name="oblique" quat="0.378943 0.237491 0.474982 0.757886" pos="0.45 0.3265 0.25"/>
    <light name="key_light" pos="0.1 0.6 0.5" dir="0 -0.780869 -0.624695" diffuse="0.8 0.8 0.8"/>
    <body name="palm">
      <geom name="palm" size="0.03 0.0385 0.009" pos="-0.045 -0.0235 0" type="box" contype="0" conaffinity="0" material="bone"/>
      <body name="index_base">
        <geom name="index_metacarpal" size="0.0088 0.029" pos="-0.041 0 0" quat="0.707107 0 -0.707107 0" type="capsule" contype="0" conaffinity="0" material="bone"/>
        <site name="index_FS_origin" size="0.0015" pos="-0.065 0 0.00889885"/>
        <site name="index_FS_MCP_in" size="0.001" pos="-0.0379712 0 0.00889885"/>
        <site name="index_FS_MCP_side" size="0.001" pos="-0.00902971 0 -0.05121"/>
        <site name="index_IOr_origin" size="0.0015" pos="-0.065 0.0175 0.00410716"/>
        <site name="index_IOr_MCP_in" size="0.001" pos="-0.0175252 0.0175 0.00410716"/>
        <site name="index_IOr_MCP_side" size="0.001" pos="-0.00416756 0.0175 -0.0236354"/>
        <site name="index_IOu_origin" size="0.0015" pos="-0.065 -0.0175 0.00410716"/>
        <site name="index_IOu_MCP_in" size="0.001" pos="-0.0175252 -0.0175 0.00410716"/>
        <site name="index_IOu_MCP_side" size="0.001" pos="-0.00416756 -0.0175 -0.0236354"/>
        <site name="index_FP_origin" size="0.0015" pos="-0.065 0 0.00752979"/>
        <site name="index_FP_MCP_in" size="0.001" pos="-0.0321295 0 0.00752979"/>
        <site name="index_FP_MCP_side" size="0.001" pos="-0.00764052 0 -0.0433315"/>
        <site name="index_ED_origin" size="0.0015" pos="-0.065 0 0.00320173"/>
        <site name="index_ED_MCP_in" size="0.001" pos="-0.0268095 0 0.00320173"/>
        <site name="index_ED_MCP_side" size="0.001" pos="0.00625133 0 0.0354531"/>
        <body name="index_proximal">
          <inertial pos="0.049775 0 0" mass="0.15" diaginertia="1.23878e-07 0.000123878 0.000123878"/>
          <joint name="index_MCP" solreflimit="0.002" range="-0.785398 1.48353" damping="0.1" axis="0 1 0" limited="true"/>
          <joint name="index_MCP_abd" solreflimit="0.002" range="-0.349066 0.349066" damping="0.1" limited="true"/>
          <geom name="index_proximal_bone" size="0.008 0.045775" pos="0.049775 0 0" quat="0.707107 0 -0.707107 0" type="capsule" contype="0" conaffinity="0" mass="0" material="bone"/>
          <geom name="index_FS_MCP_pulley" size="0.026 0.004" quat="0.707107 -0.707107 0 0" type="cylinder" contype="0" conaffinity="0" group="3" mass="0" material="pulley"/>
          <geom name="index_IOr_MCP_pulley" size="0.012 0.004" pos="0 0.0175 0" quat="0.707107 -0.707107 0 0" type="cylinder" contype="0" conaffinity="0" group="3" mass="0" material="pulley"/>
          <geom name="index_IOu_MCP_pulley" size="0.012 0.004" pos="0 -0.0175 0" quat="0.707107 -0.707107 0 0" type="cylinder" contype="0" conaffinity="0" group="3" mass="0" material="pulley"/>
          <geom name="index_FP_MCP_pulley" size="0.022 0.004" quat="0.707107 -0.707107 0 0" type="cylinder" contype="0" conaffinity="0" group="3" mass="0" material="pulley"/>
          <geom name="index_ED_MCP_pulley" size="0.018 0.004" quat="0.707107 -0.707107 0 0" type="cylinder" contype="0" conaffinity="0" group="3" mass="0" material="pulley"/>
          <site name="index_MCP_axis" size="0.002"/>
          <site name="index_FS_MCP_out" size="0.001" pos="0.0379712 0 0.00889885"/>
          <site name="index_FS_PIP_in" size="0.001" pos="0.0761102 0 0.0100413"/>
          <site name="index_FS_PIP_side" size="0.001" pos="0.0879213 0 -0.0319495"/>
          <site name="index_IOr_MCP_out" size="0.001" pos="0.0175252 0.0175 0.00410716"/>
          <site name="index_IOr_PIP_in" size="0.001" pos="0.085191 0.0175 0.00433806"/>
          <site name="index_IOr_PIP_side" size="0.001" pos="0.10639 0.0175 0.0187939"/>
          <site name="index_IOu_MCP_out" size="0.001" pos="0.0175252 -0.0175 0.00410716"/>
          <site name="index_IOu_PIP_in" size="0.001" pos="0.085191 -0.0175 0.00433806"/>
          <site name="index_IOu_PIP_side" size="0.001" pos="0.10639 -0.0175 0.0187939"/>
          <site name="index_FP_MCP_out" size="0.001" pos="0.0321295 0 0.00752979"/>
          <site name="index_FP_PIP_in" size="0.001" pos="0.070595 0 0.012404"/>
          <site name="index_FP_PIP_side" size="0.001" pos="0.0851852 0 -0.0394671"/>
          <site name="index_ED_MCP_out" size="0.001" pos="0.0268095 0 0.00320173"/>
          <site name="index_ED_PIP_in" size="0.001" pos="0.0879565 0 0.00350255"/>
          <site name="index_ED_PIP_side" size="0.001" pos="0.105073 0 0.0151742"/>
          <site name="index_ED_T1_origin" size="0.0012" pos="0.106567 0 0.005967"/>
          <site name="index_ED_T2_origin" size="0.0012" pos="0.090708 0 0.01395"/>
          <site name="index_ED_T3_origin" size="0.0012" pos="0.109092 0 -0.005854"/>
          <site name="index_ED_T4_origin" size="0.0012" pos="0.094589 0 -0.01229"/>
          <body name="index_middle" pos="0.09955 0 0">
            <inertial pos="0.033435 0 0" mass="0.06" diaginertia="2.2358e-08 2.2358e-05 2.2358e-05"/>
            <joint name="index_PIP" solreflimit="0.002" range="-0.698132 2.0944" damping="0.1" axis="0 1 0" limited="true"/>
            <geom name="index_middle_bone" size="0.0072 0.029435" pos="0.033435 0 0" quat="0.707107 0 -0.707107 0" type="capsule" contype="0" conaffinity="0" mass="0" material="bone"/>
            <geom name="index_FS_PIP_pulley" size="0.017 0.004" quat="0.707107 -0.707107 0 0" type="cylinder" contype="0" conaffinity="0" group="3" mass="0" material="pulley"/>
            <geom name="index_IOr_PIP_pulley" size="0.01 0.004" pos="0 0.0175 0" quat="0.707107 -0.707107 0 0" type="cylinder" contype="0" conaffinity="0" group="3" mass="0" material="pulley"/>
            <geom name="index_IOu_PIP_pulley" size="0.01 0.004" pos="0 -0.0175 0" quat="0.707107 -0.707107 0 0" type="cylinder" contype="0" conaffinity="0" group="3" mass="0" material="pulley"/>
            <geom name="index_FP_PIP_pulley" size="0.021 0.004" quat="0.707107 -0.707107 0 0" type="cylinder" contype="0" conaffinity="0" group="3" mass="0" material="pulley"/>
            <geom name="index_ED_PIP_pulley" size="0.008074 0.004" quat="0.707107 -0.707107 0 0" type="cylinder" contype="0" conaffinity="0" group="3" mass="0" material="pulley"/>
            <site name="index_PIP_axis" size="0.002"/>
            <site name="index_FS_PIP_out" size="0.001" pos="0.0234398 0 0.0100413"/>
            <site name="index_FS_insertion" size="0.0015" pos="0.022 0 -0.004"/>
            <site name="index_IOr_PIP_out" size="0.001" pos="0.014359 0.0175 0.00433806"/>
            <site name="index_IOr_insertion" size="0.0015" pos="0.022 0.0175 0.004"/>
            <site name="index_IOu_PIP_out" size="0.001" pos="0.014359 -0.0175 0.00433806"/>
            <site name="index_IOu_insertion" size="0.0015" pos="0.022 -0.0175 0.004"/>
            <site name="index_FP_PIP_out" size="0.001" pos="0.028955 0 0.012404"/>
            <site name="index_FP_DIP_in" size="0.001" pos="0.0508233 0 0.00815494"/>
            <site name="index_FP_DIP_side" size="0.001" pos="0.0572041 0 -0.0219675"/>
            <site name="index_ED_PIP_out" size="0.001" pos="0.0115935 0 0.00350255"/>
            <site name="index_ED_insertion" size="0.0015" pos="0.012 0 0.004"/>
            <body name="index_distal" pos="0.06687 0 0">
              <inertial pos="0.021455 0 0" mass="0.025" diaginertia="3.83598e-09 3.83598e-06 3.83598e-06"/>
              <joint name="index_DIP" solreflimit="0.002" range="-0.0872665 1.74533" damping="0.05" axis="0 1 0" limited="true"/>
              <geom name="index_distal_bone" size="0.0064 0.017455" pos="0.021455 0 0" quat="0.707107 0 -0.707107 0" type="capsule" contype="0" conaffinity="0" mass="0" material="bone"/>
              <geom name="index_fingertip_pad" size="0.0064" pos="0.03891 0 0" conaffinity="0" solref="0.01" mass="0" material="bone"/>
              <geom name="index_FP_DIP_pulley" size="0.012 0.004" quat="0.707107 -0.707107 0 0" type="cylinder" contype="0" conaffinity="0" group="3" mass="0" material="pulley"/>
              <site name="index_DIP_axis" size="0.002"/>
              <site name="index_fingertip" size="0.003" pos="0.04291 0 0"/>
              <site name="index_FP_DIP_out" size="0.001" pos="0.0160467 0 0.00815494"/>
              <site name="index_FP_insertion" size="0.0015" pos="0.02 0 -0.004"/>
              <site name="index_ED_T1_insertion" size="0.0012" pos="-0.005401 0 -0.010012"/>
              <site name="index_ED_T2_insertion" size="0.0012" pos="0.00982 0 0.009333"/>
              <site name="index_ED_T3_insertion" size="0.0012" pos="0.000296 0 0.004171"/>
              <site name="index_ED_T4_insertion" size="0.0012" pos="-0.005381 0 0.002056"/>
            </body>
          </body>
        </body>
      </body>
      <body name="middle_base" pos="0 -0.047 0">
        <geom name="middle_metacarpal" size="0.0088 0.029" pos="-0.041 0 0" quat="0.707107 0 -0.707107 0" type="capsule" contype="0" conaffinity="0" material="bone"/>
        <site name="middle_FS_origin" size="0.0015" pos="-0.065 0 0.00889885"/>
        <site name="middle_FS_MCP_in" size="0.001" pos="-0.0379712 0 0.00889885"/>
        <site name="middle_FS_MCP_side" size="0.001" pos="-0.00902971 0 -0.05121"/>
        <site name="middle_IOr_origin" size="0.0015" pos="-0.065 0.0175 0.00410716"/>
        <site name="middle_IOr_MCP_in" size="0.001" pos="-0.0175252 0.0175 0.00410716"/>
        <site name="middle_IOr_MCP_side" size="0.001" pos="-0.00416756 0.0175 -0.0236354"/>
        <site name="middle_IOu_origin" size="0.0015" pos="-0.065 -0.0175 0.00410716"/>
        <site name="middle_IOu_MCP_in" size="0.001" pos="-0.0175252 -0.0175 0.00410716"/>
        <site name="middle_IOu_MCP_side" size="0.001" pos="-0.00416756 -0.0175 -0.0236354"/>
        <site name="middle_FP_origin" size="0.0015" pos="-0.065 0 0.00752979"/>
        <site name="middle_FP_MCP_in" size="0.001" pos="-0.0321295 0 0.00752979"/>
        <site name="middle_FP_MCP_side" size="0.001" pos="-0.00764052 0 -0.0433315"/>
        <site name="middle_ED_origin" size="0.0015" pos="-0.065 0 0.00320173"/>
        <site name="middle_ED_MCP_in" size="0.001" pos="-0.0268095 0 0.00320173"/>
        <site name="middle_ED_MCP_side" size="0.001" pos="0.00625133 0 0.0354531"/>
        <body name="middle_proximal">
          <inertial pos="0.0540414 0 0" mass="0.162857" diaginertia="1.5854e-07 0.00015854 0.00015854"/>
          <joint name="middle_MCP" solreflimit="0.002" range="-0.785398 1.48353" damping="0.1" axis="0 1 0" limited="true"/>
          <joint name="middle_MCP_abd" solreflimit="0.002" range="-0.349066 0.349066" damping="0.1" limited="true"/>
          <geom name="middle_proximal_bone" size="0.008 0.0500414" pos="0.0540414 0 0" quat="0.707107 0 -0.707107 0" type="capsule" contype="0" conaffinity="0" mass="0" material="bone"/>
          <geom name="middle_FS_MCP_pulley" size="0.026 0.004" quat="0.707107 -0.707107 0 0" type="cylinder" contype="0" conaffinity="0" group="3" mass="0" material="pulley"/>
          <geom name="middle_IOr_MCP_pulley" size="0.012 0.004" pos="0 0.0175 0" quat="0.707107 -0.707107 0 0" type="cylinder" contype="0" conaffinity="0" group="3" mass="0" material="pulley"/>
          <geom name="middle_IOu_MCP_pulley" size="0.012 0.004" pos="0 -0.0175 0" quat="0.707107 -0.707107 0 0" type="cylinder" contype="0" conaffinity="0" group="3" mass="0" material="pulley"/>
          <geom name="middle_FP_MCP_pulley" size="0.022 0.004" quat="0.707107 -0.707107 0 0" type="cylinder" contype="0" conaffinity="0" group="3" mass="0" material="pulley"/>
          <geom name="middle_ED_MCP_pulley" size="0.018 0.004" quat="0.707107 -0.707107 0 0" type="cylinder" contype="0" conaffinity="0" group="3" mass="0" material="pulley"/>
          <site name="middle_MCP_axis" size="0.002"/>
          <site name="middle_FS_MCP_out" size="0.001" pos="0.0379712 0 0.00889885"/>
          <site name="middle_FS_PIP_in" size="0.001" pos="0.0846431 0 0.0100413"/>
          <site name="middle_FS_PIP_side" size="0.001" pos="0.0964542 0 -0.0319495"/>
          <site name="middle_IOr_MCP_out" size="0.001" pos="0.0175252 0.0175 0.00410716"/>
          <site name="middle_IOr_PIP_in" size="0.001" pos="0.0937238 0.0175 0.00433806"/>
          <site name="middle_IOr_PIP_side" size="0.001" pos="0.114923 0.0175 0.0187939"/>
          <site name="middle_IOu_MCP_out" size="0.001" pos="0.0175252 -0.0175 0.00410716"/>
          <site name="middle_IOu_PIP_in" size="0.001" pos="0.0937238 -0.0175 0.00433806"/>
          <site name="middle_IOu_PIP_side" size="0.001" pos="0.114923 -0.0175 0.0187939"/>
          <site name="middle_FP_MCP_out" size="0.001" pos="0.0321295 0 0.00752979"/>
          <site name="middle_FP_PIP_in" size="0.001" pos="0.0791279 0 0.012404"/>
          <site name="middle_FP_PIP_side" size="0.001" pos="0.093718 0 -0.0394671"/>
          <site name="middle_ED_MCP_out" size="0.001" pos="0.0268095 0 0.00320173"/>
          <site name="middle_ED_PIP_in" size="0.001" pos="0.0964894 0 0.00350255"/>
          <site name="middle_ED_PIP_side" size="0.001" pos="0.113606 0 0.0151742"/>
          <site name="middle_ED_T1_origin" size="0.0012" pos="0.1151 0 0.005967"/>
          <site name="middle_ED_T2_origin" size="0.0012" pos="0.0992409 0 0.01395"/>
          <site name="middle_ED_T3_origin" size="0.0012" pos="0.117625 0 -0.005854"/>
          <site name="middle_ED_T4_origin" size="0.0012" pos="0.103122 0 -0.01229"/>
          <body name="middle_middle" pos="0.108083 0 0">
            <inertial pos="0.0397479 0 0" mass="0.0713287" diaginertia="3.7564e-08 3.7564e-05 3.7564e-05"/>
            <joint name="middle_PIP" solreflimit="0.002" range="-0.698132 2.0944" damping="0.1" axis="0 1 0" limited="true"/>
            <geom name="middle_middle_bone" size="0.0072 0.0357479" pos="0.0397479 0 0" quat="0.707107 0 -0.707107 0" type="capsule" contype="0" conaffinity="0" mass="0" material="bone"/>
            <geom name="middle_FS_PIP_pulley" size="0.017 0.004" quat="0.707107 -0.707107 0 0" type="cylinder" contype="0" conaffinity="0" group="3" mass="0" material="pulley"/>
            <geom name="middle_IOr_PIP_pulley" size="0.01 0.004" pos="0 0.0175 0" quat="0.707107 -0.707107 0 0" type="cylinder" contype="0" conaffinity="0" group="3" mass="0" material="pulley"/>
            <geom name="middle_IOu_PIP_pulley" size="0.01 0.004" pos="0 -0.0175 0" quat="0.707107 -0.707107 0 0" type="cylinder" contype="0" conaffinity="0" group="3" mass="0" material="pulley"/>
            <geom name="middle_FP_PIP_pulley" size="0.021 0.004" quat="0.707107 -0.707107 0 0" type="cylinder" contype="0" conaffinity="0" group="3" mass="0" material="pulley"/>
            <geom name="middle_ED_PIP_pulley" size="0.008074 0.004" quat="0.707107 -0.707107 0 0" type="cylinder" contype="0" conaffinity="0" group="3" mass="0" material="pulley"/>
            <site name="middle_PIP_axis" size="0.002"/>
            <site name="middle_FS_PIP_out" size="0.001" pos="0.0234398 0 0.0100413"/>
            <site name="middle_FS_insertion" size="0.0015" pos="0.022 0 -0.004"/>
            <site name="middle_IOr_PIP_out" size="0.001" pos="0.014359 0.0175 0.00433806"/>
            <site name="middle_IOr_insertion" size="0.0015" pos="0.022 0.0175 0.004"/>
            <site name="middle_IOu_PIP_out" size="0.001" pos="0.014359 -0.0175 0.00433806"/>
            <site name="middle_IOu_insertion" size="0.0015" pos="0.022 -0.0175 0.004"/>
            <site name="middle_FP_PIP_out" size="0.001" pos="0.028955 0 0.012404"/>
            <site name="middle_FP_DIP_in" size="0.001" pos="0.0634491 0 0.00815494"/>
            <site name="middle_FP_DIP_side" size="0.001" pos="0.0698299 0 -0.0219675"/>
            <site name="middle_ED_PIP_out" size="0.001" pos="0.0115935 0 0.00350255"/>
            <site name="middle_ED_insertion" size="0.0015" pos="0.012 0 0.004"/>
            <body name="middle_distal" pos="0.0794958 0 0">
              <inertial pos="0.023888 0 0" mass="0.0278351" diaginertia="5.29458e-09 5.29458e-06 5.29458e-06"/>
              <joint name="middle_DIP" solreflimit="0.002" range="-0.0872665 1.74533" damping="0.05" axis="0 1 0" limited="true"/>
              <geom name="middle_distal_bone" size="0.0064 0.019888" pos="0.023888 0 0" quat="0.707107 0 -0.707107 0" type="capsule" contype="0" conaffinity="0" mass="0" material="bone"/>
              <geom name="middle_fingertip_pad" size="0.0064" pos="0.0437761 0 0" conaffinity="0" solref="0.01" mass="0" material="bone"/>
              <geom name="middle_FP_DIP_pulley" size="0.012 0.004" quat="0.707107 -0.707107 0 0" type="cylinder" contype="0" conaffinity="0" group="3" mass="0" material="pulley"/>
              <site name="middle_DIP_axis" size="0.002"/>
              <site name="middle_fingertip" size="0.003" pos="0.0477761 0 0"/>
              <site name="middle_FP_DIP_out" size="0.001" pos="0.0160467 0 0.00815494"/>
              <site name="middle_FP_insertion" size="0.0015" pos="0.02 0 -0.004"/>
              <site name="middle_ED_T1_insertion" size="0.0012" pos="-0.005401 0 -0.010012"/>
              <site name="middle_ED_T2_insertion" size="0.0012" pos="0.00982 0 0.009333"/>
              <site name="middle_ED_T3_insertion" size="0.0012" pos="0.000296 0 0.004171"/>
              <site name="middle_ED_T4_insertion" size="0.0012" pos="-0.005381 0 0.002056"/>
            </body>
          </body>
        </body>
      </body>
    </body>
    <body name="index_key" pos="0.075 0 -0.075" gravcomp="1">
      <joint name="key" type="slide" solreflimit="0.002" stiffness="500" range="-0.02 0" damping="10" limited="true"/>
      <geom name="index_key_top" size="0.06 0.021 0.02" pos="0.06 0 -0.02" type="box" contype="0" solref="0.01" rgba="0.97 0.97 0.95 1" mass="0.05"/>
    </body>
    <body name="middle_key" pos="0.075 -0.047 -0.075" gravcomp="1">
      <joint name="middle_key" type="slide" solreflimit="0.002" stiffness="500" range="-0.02 0" damping="10" limited="true"/>
      <geom name="middle_key_top" size="0.06 0.021 0.02" pos="0.06 0 -0.02" type="box" contype="0" solref="0.01" rgba="0.97 0.97 0.95 1" mass="0.05"/>
    </body>
  </worldbody>

  <tendon>
    <spatial name="index_FS" width="0.0012" rgba="0.2 0.7 0.3 1" springlength="0.263939">
      <site site="index_FS_origin"/>
      <site site="index_FS_MCP_in"/>
      <geom geom="index_FS_MCP_pulley" sidesite="index_FS_MCP_side"/>
      <site site="index_FS_MCP_out"/>
      <site site="index_FS_PIP_in"/>
      <geom geom="index_FS_PIP_pulley" sidesite="index_FS_PIP_side"/>
      <site site="index_FS_PIP_out"/>
      <site site="index_FS_insertion"/>
    </spatial>
    <spatial name="index_IOr" width="0.0012" rgba="0.95 0.8 0.1 1" springlength="0.203748">
      <site site="index_IOr_origin"/>
      <site site="index_IOr_MCP_in"/>
      <geom geom="index_IOr_MCP_pulley" sidesite="index_IOr_MCP_side"/>
      <site site="index_IOr_MCP_out"/>
      <site site="index_IOr_PIP_in"/>
      <geom geom="index_IOr_PIP_pulley" sidesite="index_IOr_PIP_side"/>
      <site site="index_IOr_PIP_out"/>
      <site site="index_IOr_insertion"/>
    </spatial>
    <spatial name="index_IOu" width="0.0012" rgba="0.8 0.55 0.05 1" springlength="0.203748">
      <site site="index_IOu_origin"/>
      <site site="index_IOu_MCP_in"/>
      <geom geom="index_IOu_MCP_pulley" sidesite="index_IOu_MCP_side"/>
      <site site="index_IOu_MCP_out"/>
      <site site="index_IOu_PIP_in"/>
      <geom geom="index_IOu_PIP_pulley" sidesite="index_IOu_PIP_side"/>
      <site site="index_IOu_PIP_out"/>
      <site site="index_IOu_insertion"/>
    </spatial>
    <spatial name="index_FP" width="0.0012" rgba="0.85 0.2 0.2 1" springlength="0.348369">
      <site site="index_FP_origin"/>
      <site site="index_FP_MCP_in"/>
      <geom geom="index_FP_MCP_pulley" sidesite="index_FP_MCP_side"/>
      <site site="index_FP_MCP_out"/>
      <site site="index_FP_PIP_in"/>
      <geom geom="index_FP_PIP_pulley" sidesite="index_FP_PIP_side"/>
      <site site="index_FP_PIP_out"/>
      <site site="index_FP_DIP_in"/>
      <geom geom="index_FP_DIP_pulley" sidesite="index_FP_DIP_side"/>
      <site site="index_FP_DIP_out"/>
      <site site="index_FP_insertion"/>
    </spatial>
    <spatial name="index_ED" width="0.0012" rgba="0.15 0.35 0.85 1" springlength="0.456196">
      <site site="index_ED_origin"/>
      <site site="index_ED_MCP_in"/>
      <geom geom="index_ED_MCP_pulley" sidesite="index_ED_MCP_side"/>
      <site site="index_ED_MCP_out"/>
      <site site="index_ED_PIP_in"/>
      <geom geom="index_ED_PIP_pulley" sidesite="index_ED_PIP_side"/>
      <site site="index_ED_PIP_out"/>
      <site site="index_ED_insertion"/>
      <pulley divisor="1"/>
      <site site="index_ED_T1_origin"/>
      <site site="index_ED_T1_insertion"/>
      <pulley divisor="1"/>
      <site site="index_ED_T2_origin"/>
      <site site="index_ED_T2_insertion"/>
      <pulley divisor="1"/>
      <site site="index_ED_T3_origin"/>
      <site site="index_ED_T3_insertion"/>
      <pulley divisor="1"/>
      <site site="index_ED_T4_origin"/>
      <site site="index_ED_T4_insertion"/>
    </spatial>
    <spatial name="middle_FS" width="0.0012" rgba="0.2 0.7 0.3 1" springlength="0.272469">
      <site site="middle_FS_origin"/>
      <site site="middle_FS_MCP_in"/>
      <geom geom="middle_FS_MCP_pulley" sidesite="middle_FS_MCP_side"/>
      <site site="middle_FS_MCP_out"/>
      <site site="middle_FS_PIP_in"/>
      <geom geom="middle_FS_PIP_pulley" sidesite="middle_FS_PIP_side"/>
      <site site="middle_FS_PIP_out"/>
      <site site="middle_FS_insertion"/>
    </spatial>
    <spatial name="middle_IOr" width="0.0012" rgba="0.95 0.8 0.1 1" springlength="0.212281">
      <site site="middle_IOr_origin"/>
      <site site="middle_IOr_MCP_in"/>
      <geom geom="middle_IOr_MCP_pulley" sidesite="middle_IOr_MCP_side"/>
      <site site="middle_IOr_MCP_out"/>
      <site site="middle_IOr_PIP_in"/>
      <geom geom="middle_IOr_PIP_pulley" sidesite="middle_IOr_PIP_side"/>
      <site site="middle_IOr_PIP_out"/>
      <site site="middle_IOr_insertion"/>
    </spatial>
    <spatial name="middle_IOu" width="0.0012" rgba="0.8 0.55 0.05 1" springlength="0.212281">
      <site site="middle_IOu_origin"/>
      <site site="middle_IOu_MCP_in"/>
      <geom geom="middle_IOu_MCP_pulley" sidesite="middle_IOu_MCP_side"/>
      <site site="middle_IOu_MCP_out"/>
      <site site="middle_IOu_PIP_in"/>
      <geom geom="middle_IOu_PIP_pulley" sidesite="middle_IOu_PIP_side"/>
      <site site="middle_IOu_PIP_out"/>
      <site site="middle_IOu_insertion"/>
    </spatial>
    <spatial name="middle_FP" width="0.0012" rgba="0.85 0.2 0.2 1" springlength="0.369324">
      <site site="middle_FP_origin"/>
      <site site="middle_FP_MCP_in"/>
      <geom geom="middle_FP_MCP_pulley" sidesite="middle_FP_MCP_side"/>
      <site site="middle_FP_MCP_out"/>
      <site site="middle_FP_PIP_in"/>
      <geom geom="middle_FP_PIP_pulley" sidesite="middle_FP_PIP_side"/>
      <site site="middle_FP_PIP_out"/>
      <site site="middle_FP_DIP_in"/>
      <geom geom="middle_FP_DIP_pulley" sidesite="middle_FP_DIP_side"/>
      <site site="middle_FP_DIP_out"/>
      <site site="middle_FP_insertion"/>
    </spatial>
    <spatial name="middle_ED" width="0.0012" rgba="0.15 0.35 0.85 1" springlength="0.514403">
      <site site="middle_ED_origin"/>
      <site site="middle_ED_MCP_in"/>
      <geom geom="middle_ED_MCP_pulley" sidesite="middle_ED_MCP_side"/>
      <site site="middle_ED_MCP_out"/>
      <site site="middle_ED_PIP_in"/>
      <geom geom="middle_ED_PIP_pulley" sidesite="middle_ED_PIP_side"/>
      <site site="middle_ED_PIP_out"/>
      <site site="middle_ED_insertion"/>
      <pulley divisor="1"/>
      <site site="middle_ED_T1_origin"/>
      <site site="middle_ED_T1_insertion"/>
      <pulley divisor="1"/>
      <site site="middle_ED_T2_origin"/>
      <site site="middle_ED_T2_insertion"/>
      <pulley divisor="1"/>
      <site site="middle_ED_T3_origin"/>
      <site site="middle_ED_T3_insertion"/>
      <pulley divisor="1"/>
      <site site="middle_ED_T4_origin"/>
      <site site="middle_ED_T4_insertion"/>
    </spatial>
  </tendon>

  <actuator>
    <general name="index_FS" tendon="index_FS" ctrlrange="0 40" ctrllimited="true" gear="-1"/>
    <general name="index_IOr" tendon="index_IOr" ctrlrange="0 40" ctrllimited="true" gear="-1"/>
    <general name="index_IOu" tendon="index_IOu" ctrlrange="0 40" ctrllimited="true" gear="-1"/>
    <general name="index_FP" tendon="index_FP" ctrlrange="0 40" ctrllimited="true" gear="-1"/>
    <general name="index_ED" tendon="index_ED" ctrlrange="0 40" ctrllimited="true" gear="-1"/>
    <general name="middle_FS" tendon="middle_FS" ctrlrange="0 40" ctrllimited="true" gear="-1"/>
    <general name="middle_IOr" tendon="middle_IOr" ctrlrange="0 40" ctrllimited="true" gear="-1"/>
    <general name="middle_IOu" tendon="middle_IOu" ctrlrange="0 40" ctrllimited="true" gear="-1"/>
    <general name="middle_FP" tendon="middle_FP" ctrlrange="0 40" ctrllimited="true" gear="-1"/>
    <general name="middle_ED" tendon="middle_ED" ctrlrange="0 40" ctrllimited="true" gear="-1"/>
  </actuator>
</mujoco>
