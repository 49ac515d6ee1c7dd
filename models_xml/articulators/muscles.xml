<!-- Muscles: MuJoCo muscle actuators on the tendons of the same name, ctrlrange 0 1,
     activation dynamics (dyntype muscle, 10 ms / 40 ms).  force: peak isometric force,
     N, both sides together (README.md, "Muscles", for sources). -->
<mujoco>
  <actuator>
    <!-- jaw openers -->
    <muscle name="digastric_anterior" class="muscle" tendon="digastric_anterior" force="80" lengthrange="0.00980 0.04971"/>
    <muscle name="lateral_pterygoid" class="muscle" tendon="lateral_pterygoid" force="134" lengthrange="0.01128 0.02079"/>
    <!-- jaw closers -->
    <muscle name="masseter" class="muscle" tendon="masseter" force="381" lengthrange="0.04714 0.06120"/>
    <muscle name="temporalis" class="muscle" tendon="temporalis" force="316" lengthrange="0.05858 0.06985"/>
    <!-- lips -->
    <muscle name="orbicularis_oris" class="muscle" tendon="orbicularis_oris" force="20" lengthrange="-0.02103 0.00996"/>
    <muscle name="orbicularis_oris_superior" class="muscle" tendon="orbicularis_oris_superior" force="10" lengthrange="-0.01154 0.00523"/>
    <muscle name="orbicularis_oris_inferior" class="muscle" tendon="orbicularis_oris_inferior" force="10" lengthrange="-0.01122 0.00568"/>
    <muscle name="levator_labii_superioris" class="muscle" tendon="levator_labii_superioris" force="6" lengthrange="0.02012 0.03961"/>
    <muscle name="depressor_labii_inferioris" class="muscle" tendon="depressor_labii_inferioris" force="6" lengthrange="0.01418 0.03584"/>
    <muscle name="buccinator" class="muscle" tendon="buccinator" force="15" lengthrange="0.07031 0.09447"/>
    <!-- tongue, extrinsic -->
    <muscle name="genioglossus_anterior" class="muscle" tendon="genioglossus_anterior" force="18" lengthrange="0.00000 0.05092"/>
    <muscle name="genioglossus_middle" class="muscle" tendon="genioglossus_middle" force="12" lengthrange="0.00077 0.05785"/>
    <muscle name="genioglossus_posterior" class="muscle" tendon="genioglossus_posterior" force="37" lengthrange="0.02175 0.04659"/>
    <muscle name="hyoglossus" class="muscle" tendon="hyoglossus" force="65" lengthrange="0.01421 0.06407"/>
    <muscle name="styloglossus" class="muscle" tendon="styloglossus" force="24" lengthrange="0.03251 0.07339"/>
    <muscle name="styloglossus_anterior" class="muscle" tendon="styloglossus_anterior" force="20" lengthrange="0.04435 0.10410"/>
    <!-- tongue, intrinsic -->
    <muscle name="superior_longitudinal" class="muscle" tendon="superior_longitudinal" force="19" lengthrange="-0.02197 0.02504"/>
    <muscle name="inferior_longitudinal" class="muscle" tendon="inferior_longitudinal" force="19" lengthrange="-0.02199 0.02324"/>
    <muscle name="superior_longitudinal_anterior" class="muscle" tendon="superior_longitudinal_anterior" force="10" lengthrange="-0.01216 0.01630"/>
    <muscle name="inferior_longitudinal_anterior" class="muscle" tendon="inferior_longitudinal_anterior" force="10" lengthrange="-0.01188 0.01403"/>
    <muscle name="superior_longitudinal_posterior" class="muscle" tendon="superior_longitudinal_posterior" force="10" lengthrange="-0.01260 0.01512"/>
    <muscle name="inferior_longitudinal_posterior" class="muscle" tendon="inferior_longitudinal_posterior" force="10" lengthrange="-0.01335 0.01319"/>
    <muscle name="transversus" class="muscle" tendon="transversus" force="50" lengthrange="-0.03047 0.02547"/>
    <muscle name="transversus_anterior" class="muscle" tendon="transversus_anterior" force="25" lengthrange="-0.01480 0.01182"/>
    <muscle name="transversus_posterior" class="muscle" tendon="transversus_posterior" force="25" lengthrange="-0.02274 0.01813"/>
    <!-- floor of the mouth -->
    <!-- verticalis (0.5.0): AS tongue3d verticalis 20 N (anatomy.md), half to each portion -->
    <muscle name="verticalis_anterior" class="muscle" tendon="verticalis_anterior" force="10" lengthrange="-0.00390 0.00353"/>
    <muscle name="verticalis_posterior" class="muscle" tendon="verticalis_posterior" force="10" lengthrange="-0.00312 0.00362"/>
    <muscle name="mylohyoid" class="muscle" tendon="mylohyoid" force="39" lengthrange="-0.00559 0.00847"/>
  </actuator>
</mujoco>
