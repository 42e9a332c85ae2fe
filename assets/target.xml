<mujoco model="mjdetumble target">
  <worldbody>
    <body name="B16" pos="-1.24437275595 -1.83793834151 -0.233764834442" quat="0.706826396311 -0.337788187896 -0.0548618603373 0.619100768757">
      <freejoint name="target_free"/>
      <inertial pos="0 0 0" mass="1000.0" diaginertia="420.0 420.0 420.0"/>
      <geom name="B16_box" class="visual" type="box" size="0.79 0.79 0.79" rgba="0.75 0.3 0.3 1"/>
      <site name="grasp_alpha" pos="0.4 0.4 0.8" size="0.03"/>
      <site name="grasp_beta" pos="0.4 0.4 -0.8" size="0.03"/>
    </body>
  </worldbody>
</mujoco>
