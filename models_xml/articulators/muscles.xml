<!-- Muscles: MuJoCo muscle actuators on the tendons of the same name, ctrlrange 0 1,
     activation dynamics (dyntype muscle, 10 ms / 40 ms).  force: peak isometric force,
     N, both sides together (README.md, "Muscles", for sources). -->
<mujoco>
  <actuator>
    <!-- jaw openers -->
    <muscle name="digastric_anterior" class="muscle" tendon="digastric_anterior" force="80" lengthrange="0.00980 0.04971"/>
    <muscle name="lateral_pterygoid" class="muscle" tendon="lateral_pterygoid" force="134" lengthrange="0.01129 0.02076"/>
    <!-- jaw closers -->
    <muscle name="masseter" class="muscle" tendon="masseter" force="381" lengthrange="0.04715 0.06120"/>
    <muscle name="temporalis" class="muscle" tendon="temporalis" force="316" lengthrange="0.05861 0.06984"/>
    <!-- lips -->
    <muscle name="orbicularis_oris" class="muscle" tendon="orbicularis_oris" force="20" lengthrange="-0.02890 0.01428"/>
    <muscle name="orbicularis_oris_superior" class="muscle" tendon="orbicularis_oris_superior" force="10" lengthrange="-0.01477 0.00659"/>
    <muscle name="orbicularis_oris_inferior" class="muscle" tendon="orbicularis_oris_inferior" force="10" lengthrange="-0.01596 0.00814"/>
    <muscle name="levator_labii_superioris" class="muscle" tendon="levator_labii_superioris" force="6" lengthrange="0.01980 0.04103"/>
    <muscle name="depressor_labii_inferioris" class="muscle" tendon="depressor_labii_inferioris" force="6" lengthrange="0.01387 0.03688"/>
    <muscle name="buccinator" class="muscle" tendon="buccinator" force="15" lengthrange="0.06839 0.09883"/>
    <!-- tongue, extrinsic -->
    <muscle name="genioglossus_anterior" class="muscle" tendon="genioglossus_anterior" force="18" lengthrange="0.00000 0.05470"/>
    <muscle name="genioglossus_middle" class="muscle" tendon="genioglossus_middle" force="12" lengthrange="0.00063 0.05849"/>
    <muscle name="genioglossus_posterior" class="muscle" tendon="genioglossus_posterior" force="37" lengthrange="0.02148 0.04796"/>
    <muscle name="hyoglossus" class="muscle" tendon="hyoglossus" force="65" lengthrange="0.01405 0.06486"/>
    <muscle name="styloglossus" class="muscle" tendon="styloglossus" force="24" lengthrange="0.02804 0.07430"/>
    <muscle name="styloglossus_anterior" class="muscle" tendon="styloglossus_anterior" force="20" lengthrange="0.03984 0.10500"/>
    <!-- tongue, intrinsic -->
    <muscle name="superior_longitudinal" class="muscle" tendon="superior_longitudinal" force="19" lengthrange="-0.02206 0.02545"/>
    <muscle name="inferior_longitudinal" class="muscle" tendon="inferior_longitudinal" force="19" lengthrange="-0.02178 0.02263"/>
    <muscle name="superior_longitudinal_anterior" class="muscle" tendon="superior_longitudinal_anterior" force="10" lengthrange="-0.01220 0.01648"/>
    <muscle name="inferior_longitudinal_anterior" class="muscle" tendon="inferior_longitudinal_anterior" force="10" lengthrange="-0.01188 0.01403"/>
    <muscle name="superior_longitudinal_posterior" class="muscle" tendon="superior_longitudinal_posterior" force="10" lengthrange="-0.01256 0.01489"/>
    <muscle name="inferior_longitudinal_posterior" class="muscle" tendon="inferior_longitudinal_posterior" force="10" lengthrange="-0.01319 0.01285"/>
    <muscle name="transversus" class="muscle" tendon="transversus" force="50" lengthrange="-0.02983 0.02527"/>
    <muscle name="transversus_anterior" class="muscle" tendon="transversus_anterior" force="25" lengthrange="-0.01479 0.01182"/>
    <muscle name="transversus_posterior" class="muscle" tendon="transversus_posterior" force="25" lengthrange="-0.02225 0.01796"/>
    <!-- floor of the mouth -->
    <!-- verticalis (0.5.0): AS tongue3d verticalis 20 N (anatomy.md), half to each portion -->
    <muscle name="verticalis_anterior" class="muscle" tendon="verticalis_anterior" force="10" lengthrange="-0.00313 0.00338"/>
    <muscle name="verticalis_posterior" class="muscle" tendon="verticalis_posterior" force="10" lengthrange="-0.00313 0.00363"/>
    <muscle name="mylohyoid" class="muscle" tendon="mylohyoid" force="39" lengthrange="-0.00560 0.00850"/>
  </actuator>
</mujoco>
