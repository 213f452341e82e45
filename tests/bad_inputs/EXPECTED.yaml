# Every malformed file in this folder, the line its problem is reported at (null: the file has no
# line to point at) and a piece of the message. tests/test_bad_input.py loads each one and checks
# that a SceneError carries a problem with this line and text.
assignment_not_an_edge.yaml:        {line: 6, message: "is not a side of any face"}
axis_length_zero.yaml:              {line: 12, message: "has length 0"}
axis_without_angle.yaml:            {line: 12, message: "add angle"}
bad_crease_name.yaml:               {line: 10, message: "is not a crease name"}
binary_garbage.yaml:                {line: 1, message: "binary, not text"}
clockwise_face.yaml:                {line: 5, message: "listed clockwise"}
control_character.yaml:             {line: 7, message: "U+0007 is not allowed"}
crease_name_too_long.yaml:          {line: 9, message: "is not a crease name"}
damping_too_large.yaml:             {line: 8, message: "less than or equal to 1000000"}
disconnected_pattern.yaml:          {line: 5, message: "falls apart into 2 pieces"}
dt_negative.yaml:                   {line: 7, message: "greater than 0, got -0.001"}
dt_too_large.yaml:                  {line: 8, message: "less than or equal to 10"}
duplicate_effects.yaml:             {line: 8, message: "a second gravity effect"}
duplicate_key.yaml:                 {line: 9, message: "duplicate key 'dt' (first given at line 7)"}
duplicate_top_level_key.yaml:       {line: 11, message: "duplicate key 'pattern'"}
duplicate_vertices.yaml:            {line: 4, message: "vertex 6 coincides with vertex 1"}
easing_unknown.yaml:                {line: 8, message: "got 'bounce' (allowed: linear | ease-in | ease-out | ease-in-out"}
empty.yaml:                         {line: null, message: "the file is empty"}
empty_faces.yaml:                   {line: 5, message: "needs at least 1 item, got 0"}
face_index_out_of_range.yaml:       {line: 12, message: "face 7 does not exist"}
face_position_too_far.yaml:         {line: 9, message: "sheet sizes from the sheet"}
face_with_two_vertices.yaml:        {line: 5, message: "needs at least 3 items, got 2"}
fold_angle_out_of_range.fold:       {line: 58, message: "fold angle 270 is outside -180..180"}
fold_angle_out_of_range.yaml:       {line: 10, message: "less than or equal to 180, got 270"}
fold_edge_lengths_differ.fold:      {line: 46, message: "one value per edge of edges_vertices (5), got 3"}
fold_folded_form_3d.fold:           {line: 45, message: "does not unfold flat"}
fold_integer_1e30.fold:             {line: 4, message: "coordinate beyond"}
fold_integer_too_long.fold:         {line: 4, message: "must be finite"}
fold_invalid_json.fold:             {line: 46, message: "not valid JSON"}
fold_nan.fold:                      {line: 15, message: "must be finite"}
fold_no_faces.fold:                 {line: 1, message: "no faces_vertices"}
fold_not_an_object.fold:            {line: 1, message: "expected a JSON object"}
fold_overlapping_faces.fold:        {line: 71, message: "face 2 overlaps face 0"}
fold_reference_bad.yaml:            {line: 4, message: "cannot be used as it is"}
fold_reference_device.yaml:         {line: 3, message: "is a character device"}
fold_unknown_assignment.fold:       {line: 51, message: "unknown assignment 'Q'; allowed: B (boundary)"}
fold_vertex_index_out_of_range.fold: {line: 66, message: "vertex index 7 is not a vertex"}
fps_zero.yaml:                      {line: 12, message: "greater than or equal to 1, got 0"}
hold_negative.yaml:                 {line: 11, message: "greater than or equal to 0, got -0.5 (allowed: seconds this key is held"}
inbetweens_huge.yaml:               {line: 10, message: "less than or equal to 10000, got 1000000"}
inbetweens_negative.yaml:           {line: 12, message: "greater than or equal to 0, got -1"}
inbetweens_sexagesimal.yaml:        {line: 7, message: "valid integer"}
infinite_dt.yaml:                   {line: 7, message: "finite number, got inf"}
integer_too_long.yaml:              {line: 7, message: "5,000 digits is too long to read"}
iterations_too_many.yaml:           {line: 8, message: "less than or equal to 100000"}
missing_fold_file.yaml:             {line: 4, message: "FOLD file not found"}
missing_pattern.yaml:               {line: 2, message: "required key 'pattern' is missing"}
missing_root_face.yaml:             {line: 11, message: "root face 5 does not exist"}
missing_version.yaml:               {line: 2, message: "required key 'origami-anim' is missing"}
nan_fold_angle.yaml:                {line: 10, message: "finite number, got nan"}
nan_vertex.yaml:                    {line: 4, message: "finite number, got nan"}
nonconvex_face.yaml:                {line: 5, message: "is not convex"}
not_a_crease.yaml:                  {line: 10, message: "0-1 is not a crease: it is a boundary edge"}
not_utf8.yaml:                      {line: 2, message: "not UTF-8"}
one_keyframe.yaml:                  {line: 8, message: "needs at least 2 items, got 1"}
only_comments.yaml:                 {line: null, message: "the file is empty"}
overlapping_faces.yaml:             {line: 5, message: "face 2 overlaps face 0"}
pose_flat_with_angles.yaml:         {line: 10, message: "stands alone"}
pose_folded_inline.yaml:            {line: 10, message: "takes the fold angles of a FOLD pattern"}
quaternion_norm_zero.yaml:          {line: 12, message: "has norm 0"}
quaternion_not_unit.yaml:           {line: 12, message: "has norm 2"}
quaternion_three_numbers.yaml:      {line: 12, message: "item 3 is missing"}
relaxation_two.yaml:                {line: 8, message: "less than 2, got 2"}
rotation_share_too_large.yaml:      {line: 8, message: "less than or equal to 1, got 1.5"}
self_intersecting_face.yaml:        {line: 5, message: "crosses itself"}
sheet_far_from_origin.yaml:         {line: 4, message: "sheet sizes from the origin"}
sheet_too_small.yaml:               {line: 4, message: "smaller than 1e-06"}
stiffness_too_large.yaml:           {line: 8, message: "less than or equal to 1000000"}
syntax_bad_indentation.yaml:        {line: 8, message: "YAML syntax error: mapping values are not allowed"}
syntax_unclosed_bracket.yaml:       {line: 6, message: "flow sequence that starts at line 5"}
syntax_unterminated_quote.yaml:     {line: 11, message: "quoted scalar that starts at line 10"}
tab_indentation.yaml:               {line: 7, message: "tab character in indentation"}
too_many_frames.yaml:               {line: 7, message: "over the 4,000 MB budget"}
top_level_list.yaml:                {line: 2, message: "a scene file is a YAML mapping"}
two_documents.yaml:                 {line: 11, message: "more than one YAML document"}
unknown_assignment.yaml:            {line: 6, message: "got 'X'"}
unknown_effect.yaml:                {line: 12, message: "unknown effect 'wind'; allowed: gravity"}
unknown_interpolation.yaml:         {line: 12, message: "got 'cubic'"}
unknown_key_correction.yaml:        {line: 7, message: "unknown key 'dtt'; did you mean 'dt'?"}
unknown_key_top.yaml:               {line: 6, message: "unknown key 'corection'"}
vertex_index_out_of_range.yaml:     {line: 5, message: "vertex 9 does not exist"}
vertex_repeated_in_face.yaml:       {line: 5, message: "lists vertex 3 twice"}
wrong_type_carry.yaml:              {line: 8, message: "valid boolean"}
wrong_type_fps.yaml:                {line: 12, message: "valid integer"}
wrong_type_vertices.yaml:           {line: 4, message: "expected a list, got 6"}
wrong_version.yaml:                 {line: 2, message: "unsupported format version 2"}
zero_area_face.yaml:                {line: 5, message: "has zero area"}
