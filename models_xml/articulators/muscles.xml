<!-- Muscles: MuJoCo muscle actuators on the tendons of the same name, ctrlrange 0 1,
     activation dynamics (dyntype muscle, 10 ms / 40 ms).  force: peak isometric force,
     N, both sides together (README.md, "Muscles", for sources). -->
<mujoco>
  <actuator>
    <!-- jaw openers -->
    <muscle name="digastric_anterior" class="muscle" tendon="digastric_anterior" force="80" lengthrange="0.01105 0.04946"/>
    <muscle name="lateral_pterygoid" class="muscle" tendon="lateral_pterygoid" force="134" lengthrange="0.01134 0.02050"/>
    <!-- jaw closers -->
    <muscle name="masseter" class="muscle" tendon="masseter" force="381" lengthrange="0.04724 0.06069"/>
    <muscle name="temporalis" class="muscle" tendon="temporalis" force="316" lengthrange="0.05879 0.06881"/>
    <!-- lips -->
    <muscle name="orbicularis_oris" class="muscle" tendon="orbicularis_oris" force="20" lengthrange="-0.01898 0.01006"/>
    <muscle name="orbicularis_oris_superior" class="muscle" tendon="orbicularis_oris_superior" force="10" lengthrange="-0.00947 0.00495"/>
    <muscle name="orbicularis_oris_inferior" class="muscle" tendon="orbicularis_oris_inferior" force="10" lengthrange="-0.00998 0.00520"/>
    <muscle name="levator_labii_superioris" class="muscle" tendon="levator_labii_superioris" force="6" lengthrange="0.02047 0.03790"/>
    <muscle name="depressor_labii_inferioris" class="muscle" tendon="depressor_labii_inferioris" force="6" lengthrange="0.01418 0.03583"/>
    <muscle name="buccinator" class="muscle" tendon="buccinator" force="15" lengthrange="0.07128 0.09227"/>
    <!-- tongue, extrinsic -->
    <muscle name="genioglossus_anterior" class="muscle" tendon="genioglossus_anterior" force="18" lengthrange="0.00000 0.05483"/>
    <muscle name="genioglossus_middle" class="muscle" tendon="genioglossus_middle" force="12" lengthrange="0.00356 0.05714"/>
    <muscle name="genioglossus_posterior" class="muscle" tendon="genioglossus_posterior" force="37" lengthrange="0.02576 0.04645"/>
    <muscle name="hyoglossus" class="muscle" tendon="hyoglossus" force="65" lengthrange="0.01392 0.06486"/>
    <muscle name="styloglossus" class="muscle" tendon="styloglossus" force="24" lengthrange="0.03312 0.06852"/>
    <muscle name="styloglossus_anterior" class="muscle" tendon="styloglossus_anterior" force="20" lengthrange="0.04212 0.09952"/>
    <!-- tongue, intrinsic -->
    <muscle name="superior_longitudinal" class="muscle" tendon="superior_longitudinal" force="19" lengthrange="-0.02657 0.02767"/>
    <muscle name="inferior_longitudinal" class="muscle" tendon="inferior_longitudinal" force="19" lengthrange="-0.02122 0.02054"/>
    <muscle name="superior_longitudinal_anterior" class="muscle" tendon="superior_longitudinal_anterior" force="10" lengthrange="-0.01320 0.01464"/>
    <muscle name="inferior_longitudinal_anterior" class="muscle" tendon="inferior_longitudinal_anterior" force="10" lengthrange="-0.01054 0.01353"/>
    <muscle name="superior_longitudinal_posterior" class="muscle" tendon="superior_longitudinal_posterior" force="10" lengthrange="-0.01362 0.01412"/>
    <muscle name="inferior_longitudinal_posterior" class="muscle" tendon="inferior_longitudinal_posterior" force="10" lengthrange="-0.01176 0.01194"/>
    <muscle name="transversus" class="muscle" tendon="transversus" force="50" lengthrange="-0.02944 0.02860"/>
    <muscle name="transversus_anterior" class="muscle" tendon="transversus_anterior" force="25" lengthrange="-0.01393 0.01184"/>
    <muscle name="transversus_posterior" class="muscle" tendon="transversus_posterior" force="25" lengthrange="-0.01838 0.01733"/>
    <!-- floor of the mouth -->
    <muscle name="mylohyoid" class="muscle" tendon="mylohyoid" force="39" lengthrange="-0.00545 0.00775"/>
  </actuator>
</mujoco>
