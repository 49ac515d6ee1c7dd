<!-- Tendons: one per muscle, named as the muscle.  Spatial tendons run straight between
     origin and insertion sites (no wrapping); intrinsic muscles of the lips and tongue are
     fixed tendons: exact linear functions of the joints (README.md, "Muscles"). -->
<mujoco>
  <tendon>
    <!-- jaw -->
    <spatial name="digastric_anterior" class="tendon">
      <site site="hyoid"/> <site site="digastric_insertion"/>
    </spatial>
    <spatial name="lateral_pterygoid" class="tendon">
      <site site="lateral_pterygoid_origin"/> <site site="lateral_pterygoid_insertion"/>
    </spatial>
    <spatial name="masseter" class="tendon">
      <site site="masseter_origin"/> <site site="masseter_insertion"/>
    </spatial>
    <spatial name="temporalis" class="tendon">
      <site site="temporalis_origin"/> <site site="temporalis_insertion"/>
    </spatial>
    <!-- lips -->
    <!-- orbicularis oris (outer ring): the sphincter shortens as the lips protrude and come
         together (incompressible lips bulge forward when the ring narrows) -->
    <fixed name="orbicularis_oris" class="tendon">
      <joint joint="ul_protrude" coef="-1"/>
      <joint joint="ll_protrude" coef="-1"/>
      <joint joint="ul_raise" coef="0.3"/>
      <joint joint="ll_raise" coef="-0.3"/>
    </fixed>
    <!-- its upper and lower lip portions (separately innervated: buccal and marginal
         mandibular branches of the facial nerve), each the whole ring's terms of one lip -->
    <fixed name="orbicularis_oris_superior" class="tendon">
      <joint joint="ul_protrude" coef="-1"/> <joint joint="ul_raise" coef="0.3"/>
    </fixed>
    <fixed name="orbicularis_oris_inferior" class="tendon">
      <joint joint="ll_protrude" coef="-1"/> <joint joint="ll_raise" coef="-0.3"/>
    </fixed>
    <spatial name="levator_labii_superioris" class="tendon">
      <site site="levator_labii_origin"/> <site site="ul_levator_insertion"/>
    </spatial>
    <spatial name="depressor_labii_inferioris" class="tendon">
      <site site="depressor_labii_origin"/> <site site="ll_depressor_insertion"/>
    </spatial>
    <spatial name="buccinator" class="tendon">
      <site site="ul_buccinator_insertion"/> <site site="modiolus_left"/> <site site="ll_buccinator_insertion"/>
    </spatial>
    <!-- tongue, extrinsic -->
    <spatial name="genioglossus_anterior" class="tendon">
      <site site="genial_tubercle"/> <site site="gga_insertion"/>
    </spatial>
    <spatial name="genioglossus_middle" class="tendon">
      <site site="genial_tubercle"/> <site site="ggm_insertion"/>
    </spatial>
    <spatial name="genioglossus_posterior" class="tendon">
      <site site="genial_tubercle"/> <site site="ggp_insertion"/>
    </spatial>
    <spatial name="hyoglossus" class="tendon">
      <site site="hyoid"/> <site site="hg_insertion"/>
    </spatial>
    <spatial name="styloglossus" class="tendon">
      <site site="styloid"/> <site site="sg_insertion"/>
    </spatial>
    <!-- styloglossus, anterior portion: its fibres continue along the side of the tongue to
         the blade (segment 4), so the blade is pulled back and up apart from the dorsum -->
    <spatial name="styloglossus_anterior" class="tendon">
      <site site="styloid"/> <site site="sga_insertion"/>
    </spatial>
    <!-- tongue, intrinsic: a fibre at distance r from the centreline changes length by
         d(stretch) + r d(bend) on the dorsal side and d(stretch) - r d(bend) on the
         ventral side (r: mean radius at the joint) -->
    <fixed name="superior_longitudinal" class="tendon">
      <joint joint="tongue_stretch2" coef="1"/> <joint joint="tongue_bend2" coef="0.0075"/>
      <joint joint="tongue_stretch3" coef="1"/> <joint joint="tongue_bend3" coef="0.0065"/>
      <joint joint="tongue_stretch4" coef="1"/> <joint joint="tongue_bend4" coef="0.0055"/>
      <joint joint="tongue_stretch5" coef="1"/> <joint joint="tongue_bend5" coef="0.0045"/>
    </fixed>
    <fixed name="inferior_longitudinal" class="tendon">
      <joint joint="tongue_stretch2" coef="1"/> <joint joint="tongue_bend2" coef="-0.0075"/>
      <joint joint="tongue_stretch3" coef="1"/> <joint joint="tongue_bend3" coef="-0.0065"/>
      <joint joint="tongue_stretch4" coef="1"/> <joint joint="tongue_bend4" coef="-0.0055"/>
      <joint joint="tongue_stretch5" coef="1"/> <joint joint="tongue_bend5" coef="-0.0045"/>
    </fixed>
    <!-- regional portions of the longitudinal muscles: the same fibres over the blade and
         tip (segments 4-5, anterior) or the dorsum (segments 2-3, posterior) alone, so that
         tip and dorsum bend and shorten separately (README.md, "Muscles") -->
    <fixed name="superior_longitudinal_anterior" class="tendon">
      <joint joint="tongue_stretch4" coef="1"/> <joint joint="tongue_bend4" coef="0.0055"/>
      <joint joint="tongue_stretch5" coef="1"/> <joint joint="tongue_bend5" coef="0.0045"/>
    </fixed>
    <fixed name="inferior_longitudinal_anterior" class="tendon">
      <joint joint="tongue_stretch4" coef="1"/> <joint joint="tongue_bend4" coef="-0.0055"/>
      <joint joint="tongue_stretch5" coef="1"/> <joint joint="tongue_bend5" coef="-0.0045"/>
    </fixed>
    <fixed name="superior_longitudinal_posterior" class="tendon">
      <joint joint="tongue_stretch2" coef="1"/> <joint joint="tongue_bend2" coef="0.0075"/>
      <joint joint="tongue_stretch3" coef="1"/> <joint joint="tongue_bend3" coef="0.0065"/>
    </fixed>
    <fixed name="inferior_longitudinal_posterior" class="tendon">
      <joint joint="tongue_stretch2" coef="1"/> <joint joint="tongue_bend2" coef="-0.0075"/>
      <joint joint="tongue_stretch3" coef="1"/> <joint joint="tongue_bend3" coef="-0.0065"/>
    </fixed>
    <!-- transversus: narrowing the tongue lengthens it (incompressible), so its length is
         minus the sum of the segment stretches -->
    <fixed name="transversus" class="tendon">
      <joint joint="tongue_stretch1" coef="-1"/> <joint joint="tongue_stretch2" coef="-1"/>
      <joint joint="tongue_stretch3" coef="-1"/> <joint joint="tongue_stretch4" coef="-1"/>
      <joint joint="tongue_stretch5" coef="-1"/>
    </fixed>
    <!-- regional transversus: the same over the blade and tip (segments 4-5) or the dorsum
         and root (segments 1-3) alone (bunching one region while the other is still) -->
    <fixed name="transversus_anterior" class="tendon">
      <joint joint="tongue_stretch4" coef="-1"/> <joint joint="tongue_stretch5" coef="-1"/>
      <joint joint="tongue_thick5" coef="-0.5"/>
    </fixed>
    <fixed name="transversus_posterior" class="tendon">
      <joint joint="tongue_stretch1" coef="-1"/> <joint joint="tongue_stretch2" coef="-1"/>
      <joint joint="tongue_stretch3" coef="-1"/> <joint joint="tongue_thick3" coef="-0.5"/>
    </fixed>
    <!-- verticalis (0.5.0): its fibres run from the dorsum to the underside of the tongue, so
         shortening thins the segment: each portion pulls its segment's dorsal thickness slide
         down.  The regional transversus above thickens the same segment (coef 0.5: narrowing
         the incompressible tongue both lengthens and thickens it).  Every tendon that holds a
         thickness slide spans only that slide and joints above it in the chain (never a
         sibling branch), so implicitfast keeps its velocity coupling (README, "Tongue
         thickness"). -->
    <fixed name="verticalis_anterior" class="tendon">
      <joint joint="tongue_thick5" coef="1"/>
    </fixed>
    <fixed name="verticalis_posterior" class="tendon">
      <joint joint="tongue_thick3" coef="1"/>
    </fixed>
    <!-- mylohyoid: the sling of the floor of the mouth under the tongue; shortening lifts
         the floor and with it the tongue body (root raising) -->
    <fixed name="mylohyoid" class="tendon">
      <joint joint="tongue_root_z" coef="-1"/>
    </fixed>
  </tendon>
</mujoco>
