<!-- Lower lip (child of the jaw): protrusion (x) and raising (z) slides with passive springs.
     The capsule's upper edge (the vermilion's free margin) is 1.7 mm above the LL coil, which
     sits on the capsule's surface (README.md, "Lip closure"). -->
<mujoco>
  <body name="lower_lip">
    <joint name="ll_protrude" class="lip" axis="1 0 0" range="-0.004 0.010"/>
    <joint name="ll_raise" class="lip" axis="0 0 1" range="-0.008 0.008" stiffness="1000" damping="6"/>
    <inertial pos="0.00882 0 -0.0133" mass="0.008" diaginertia="1.5e-6 3e-7 1.5e-6"/>
    <geom name="lower_lip" class="lip" type="capsule" size="0.006" fromto="0.00882 -0.022 -0.0133 0.00882 0.022 -0.0133"/>
    <site name="LL" class="coil" pos="0.0130 0 -0.0090"/>
    <site name="ll_depressor_insertion" class="attachment" pos="0.0090 0 -0.0150"/>
    <site name="ll_buccinator_insertion" class="attachment" pos="0.0060 0 -0.0100"/>
  </body>
</mujoco>
