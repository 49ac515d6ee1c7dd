<!-- Upper lip (child of the skull): protrusion (x) and raising (z) slides with passive
     springs.  The capsule's lower edge (the vermilion's free margin, where the lips meet) is
     1.7 mm below the UL coil, which sits on the capsule's surface (the vermilion); the margin
     distance is set by VocalTractLab's JD3 bilabial closure (README.md, "Lip closure").
     Rest: 4.6 mm above the lower lip (the speech rest has the lips apart). -->
<mujoco>
  <body name="upper_lip">
    <joint name="ul_protrude" class="lip" axis="1 0 0" range="-0.004 0.010"/>
    <joint name="ul_raise" class="lip" axis="0 0 1" range="-0.006 0.008" stiffness="1000" damping="6"/>
    <inertial pos="0.00982 0 0.0033" mass="0.008" diaginertia="1.5e-6 3e-7 1.5e-6"/>
    <geom name="upper_lip" class="lip" type="capsule" size="0.006" fromto="0.00982 -0.022 0.0033 0.00982 0.022 0.0033"/>
    <site name="UL" class="coil" pos="0.0140 0 -0.0010"/>
    <site name="ul_levator_insertion" class="attachment" pos="0.0100 0 0.0060"/>
    <site name="ul_buccinator_insertion" class="attachment" pos="0.0060 0 0.0000"/>
  </body>
</mujoco>
