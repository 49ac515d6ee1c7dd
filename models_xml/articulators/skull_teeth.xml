<!-- The fixed skull (child geoms and sites of body "skull"): upper incisor, upper dental
     arch (visual), hard palate, velum, posterior pharyngeal wall, and the skull-side muscle
     attachment sites.  Coordinates: model frame, metres (README.md, "Skull"). -->
<mujoco>
  <!-- upper central incisor: crown 10 mm, tip at the origin, labial face ~20 deg proclined -->
  <geom name="upper_incisor" class="hard" type="capsule" size="0.0015" fromto="-0.0008 0 0.0012 -0.0040 0 0.0100"/>
  <!-- upper dental arch (premolars, molars), one per side, visual only -->
  <geom name="upper_teeth_left" class="bone" type="capsule" size="0.004" fromto="-0.012 0.018 0.004 -0.045 0.026 0.004"/>
  <geom name="upper_teeth_right" class="bone" type="capsule" size="0.004" fromto="-0.012 -0.018 0.004 -0.045 -0.026 0.004"/>
  <!-- alveolar ridge and hard palate (oral surface 48.5 mm long, vault 8.6 mm above the
       dental cervical line at z = 0.010 m): capsules of radius 3 mm whose lower surface is
       the palate; the alveolar ridge (r 2 mm, 0.8.0) where VocalTractLab JD3's neutral has
       its upper cover behind the incisor: one line from (-6.7, 6.4) to (-12.2, 13.4) mm
       (README.md, "Dimensions") -->
  <geom name="alveolar_ridge" class="hard" type="capsule" size="0.002" fromto="-0.00513 0 0.00764 -0.0116 0 0.0159"/>
  <geom name="palate_front" class="hard" type="capsule" size="0.003" fromto="-0.0135 0 0.0185 -0.0220 0 0.0220"/>
  <geom name="palate_vault" class="hard" type="capsule" size="0.003" fromto="-0.0220 0 0.0220 -0.0340 0 0.0230"/>
  <geom name="palate_back" class="hard" type="capsule" size="0.003" fromto="-0.0340 0 0.0230 -0.0485 0 0.0200"/>
  <!-- soft palate (velum, 20 mm) and uvula (9 mm), back and down from the hard palate along
       VocalTractLab JD3's neutral soft palate (0.7.0; README.md, "Dimensions") -->
  <geom name="velum" class="soft_wall" type="capsule" size="0.004" fromto="-0.0495 0 0.0200 -0.0685 0 0.0145"/>
  <geom name="uvula" class="soft_wall" type="capsule" size="0.004" fromto="-0.0685 0 0.0145 -0.0745 0 0.0080"/>
  <!-- posterior pharyngeal wall, 12-14 mm behind the tongue root at rest -->
  <geom name="pharynx_wall" class="soft_wall" type="capsule" size="0.004" fromto="-0.0860 0 0.0150 -0.0840 0 -0.0500"/>
  <!-- cranium, maxilla and zygomatic arch, visual only -->
  <geom name="maxilla" class="bone" type="box" size="0.025 0.028 0.004" pos="-0.030 0 0.030"/>
  <geom name="zygomatic_arch" class="bone" type="capsule" size="0.004" fromto="-0.030 0.048 0.028 -0.072 0.052 0.032"/>

  <!-- muscle origins on the skull (bilateral muscles lumped onto the midsagittal plane) -->
  <site name="temporalis_origin" class="attachment" pos="-0.070 0 0.080"/>
  <site name="masseter_origin" class="attachment" pos="-0.048 0 0.025"/>
  <site name="lateral_pterygoid_origin" class="attachment" pos="-0.060 0 0.030"/>
  <site name="hyoid" class="attachment" pos="-0.042 0 -0.050"/>
  <site name="styloid" class="attachment" pos="-0.090 0 0.018"/>
  <site name="levator_labii_origin" class="attachment" pos="0.006 0 0.035"/>
  <site name="modiolus_left" class="attachment" pos="-0.020 0.030 -0.004"/>
</mujoco>
