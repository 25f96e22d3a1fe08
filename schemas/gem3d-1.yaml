# gem3d file schema, major version 1.
#
# One document describes every file kind gem3d writes. A file declares its kind in the
# root attribute `gem3d_kind` and the schema version it follows in `gem3d_schema_version`;
# this whole document is cached inside every file (/specifications/gem3d/<version>, JSON)
# so an old file stays readable and checkable after the schema moves on.
#
# How to read it
# - A group or dataset whose name is in braces ({subject}, {video}, ...) stands for any
#   number of members, each named by an id: see `ids` below for its grammar.
# - `shape` lists named dimensions (see `dimensions`) or integers; a named dimension has one
#   value across its scope (e.g. every per-frame dataset of one video shares that video's T).
#   "T+1" means one more than T. "*" is any length.
# - `required` is true unless written otherwise; `kinds` limits a member to some file kinds;
#   `required_in` makes it required only in those kinds; `optional_if: ATTR` (or a list
#   `[ATTR, ...]`) relaxes the requirement when the enclosing group has a true attribute ATTR
#   (any of them).
# - `units` and `frame` say what numbers mean. Frames: `head` (a subject's head frame:
#   x toward the subject's left, y up, z out of the face; mm), `camera` (right-handed, OpenCV:
#   x right, y down, +z into the scene; mm), `world` (the generator's scene frame, y up,
#   z toward the viewer, origin at the head's rest position; mm), `field_px` (pixels of one
#   640x240 NTSC field, integer values at pixel centres; in a video scanned by another
#   scanner, pixels of its texture camera, /videos/{video}/camera), `uv` (texture coordinates in [0,1],
#   v = 0 at the bottom row of the texture image, as in OBJ), `projector_px` (projector pixels).
#   A scanned video without a camera has its meshes, pose, landmarks and range points in the
#   scanner's own frame where this document says `camera`.
# - `storage` is how writers lay a dataset out: chunked per frame (`chunk: frame`) with
#   HDF5's fletcher32 checksum, gzip for meshes and small arrays, none for images.
# - `ref` names the group whose members a string value must be (e.g. a video's subject).
# - Severity: a missing required item, a wrong dtype or shape, an inconsistent dimension,
#   a non-finite value where `finite` is set, a broken reference or an out-of-range index is
#   an error; an item the schema does not know is a warning.
name: gem3d
version: 1.5.0
doc: >-
  Files of the gem3d toolkit for 3D facial-expression video: generator ground truth,
  structured-light captures, the registered expression database, and (in later versions)
  trained models, edits and results.

# The one grammar of ids: the names of subjects, videos, sessions, splits and folds (the members
# written in braces) and every value that refers to one. Checked wherever a name enters gem3d
# (curation, scan folder names, annotation files) and by the validator.
ids:
  pattern: "[A-Za-z0-9][A-Za-z0-9_.-]*"
  doc: >-
    An id is one or more ASCII letters, digits, '_', '-' and '.', starting with a letter or a
    digit (so never empty, never '.' or '..', and never holding '/', a space or a control
    character); the whole name must match.

enums:
  expression: [anger, disgust, fear, sadness, happiness, surprise]
  video_kind: [basic, transition, blend]
  sex: [female, male, unknown]
  label_source: [annotated, derived, generator]
  split_type: [holdout, leave_one_subject_out, kfold]
  neutral_source: [annotated, first_frame, generator, consensus, neutral_scan]  # neutral_scan: 1.5.0
  # Per-frame validity reason codes of /videos/{video}/flags/reason (index = code).
  frame_reason:
    - ok              # 0: frame is valid
    - missing_frame   # 1: the capture has no data for this frame (dropped)
    - bad_field       # 2: raw fields of wrong size, dtype or content
    - no_pattern      # 3: no projected pattern visible (projector off, face out of view)
    - decode_failed   # 4: too few boundaries decoded to reconstruct geometry
    - first_frame     # 5: first frame of a video: only one pattern seen, no geometry yet
    - tracking_lost   # 6: a feature point failed the tracker's forward-backward check
    - fit_failed      # 7: mesh fitting did not converge
    - bridged         # 8: mesh interpolated from neighbouring frames
    - scan_unreadable # 9: an input scan file did not parse (or an image is not of its camera's size)
    - implausible_landmarks # 10: a scan's landmarks are not a face's feature points: their similarity residual to the generic model's is too large, or their scale jumps from the neighbour frames' (1.4.0)
  # What a scanned video's folder held (gem3d build on a folder of per-frame scans).
  scan_layout: [textured, landmarks, registered]
  # The unit a scanned video's scan files were in (1.4.0).
  scan_units: [mm, cm, m]

dimensions:
  T: {scope: video, doc: frames in one video}
  N: {scope: video, doc: range points of all frames of one video}
  V: {scope: file, doc: vertices of the coarse mesh (268 in the paper's model)}
  F: {scope: file, doc: quads of the coarse mesh (244 in the paper's model)}
  Vd: {scope: file, doc: vertices of the dense mesh (4856 in the paper's model)}
  Fd: {scope: file, doc: quads of the dense mesh (4756 in the paper's model)}
  L: {scope: file, doc: named feature points (22 in the paper's model)}
  R: {scope: file, doc: rigid vertices of the coarse mesh}
  Rd: {scope: file, doc: rigid vertices of the dense mesh}
  Ri: {scope: region, doc: coarse vertices of one region}
  Rid: {scope: region, doc: dense vertices of one region}
  A: {scope: file, doc: action units of the generator}
  P: {scope: subject, doc: identity parameters of a generated subject}
  Hf: {scope: file, doc: "rows of one camera field (240 for NTSC; a database of scans: rows of their texture images)"}
  Wf: {scope: file, doc: "columns of one camera field (640 for NTSC; a database of scans: columns of their texture images)"}
  Ht: {scope: subject, doc: rows of a subject's albedo texture image}
  Wt: {scope: subject, doc: columns of a subject's albedo texture image}
  Ns: {scope: file, doc: training subjects of a model}
  Nv: {scope: file, doc: training videos of a model}
  M: {scope: file, doc: "embedded training points of a model (its training videos, resampled)"}
  D: {scope: file, doc: "features of a deformation vector (3 V: the coarse standard model's vertices)"}
  Pc: {scope: file, doc: principal components the manifold's distances are taken in}
  C: {scope: file, doc: clusters of a model's probabilistic model}
  Te: {scope: file, doc: frames of an edited video}

kinds:
  subjects:
    doc: >-
      What the synthetic-subject generator writes: identities, textures and, per video,
      the exact meshes, head pose, action-unit activations and labels. The ground truth
      every other stage is scored against.
  captures:
    doc: >-
      What a structured-light scanner records: sessions with their rig calibration, and
      per video the raw camera fields (pattern and complement), the first frame's hand
      annotation of the feature points and, for simulated captures, a copy of the ground
      truth that only evaluation reads.
  database:
    doc: >-
      The registered 3D expression database: calibration, the generic model, subjects with
      their neutral meshes, and per video texture, range data, tracked feature points,
      fitted coarse and dense meshes, head pose, labels and validity flags; named splits.
      Raw fields are kept inside or in a companion captures file in the same folder. Videos
      registered from per-frame scans of other scanners (`scanned`) have no session or raw
      fields, texture, range pixels and tracked points only where the scanner gave images
      and a camera, and range points only where its scans are not already in the generic
      model's topology.
  model:
    doc: >-
      A trained generalized expression manifold (gem3d train): the standard model, the
      training frames' deformations transferred onto it, resampled and embedded by
      Lipschitz embedding with geodesic distance, and the probabilistic model on the
      manifold (clusters and probability tables), with the training parameters, subjects
      and the content id of the database it was trained on. No pickled objects: arrays and
      documented attributes only.
  edit:
    doc: >-
      One probe video with its expression edited (gem3d edit): the edited dense meshes and
      images, the frames the mapping function fired on, the training frame each used, and
      the posterior it was recognised with; with the content ids of the model and the
      database, and the mapping function as declared.

root:
  doc: The file's root group.
  attributes:
    - {name: gem3d_kind, dtype: str, enum: [subjects, captures, database, model, edit], doc: the file kind}
    - {name: gem3d_schema_version, dtype: str, doc: "schema version the file follows (MAJOR.MINOR.PATCH)"}
    - {name: gem3d_version, dtype: str, identity: false, doc: version of the software that wrote the file}
    - {name: created, dtype: str, identity: false, doc: "creation time, ISO 8601 UTC"}
    - {name: content_id, dtype: str, required: false, identity: false, doc: "sha256 of the file's data arrays and meaningful attributes, written when the file is closed"}
    - {name: description, dtype: str, required: false, doc: free text about the file}
    - {name: raw_companion, dtype: str, required: false, kinds: [database], doc: "file name (same folder) of the captures file holding this database's raw fields"}
    - {name: raw_companion_id, dtype: str, required: false, kinds: [database], doc: content id of the raw companion file}
    - {name: source_ids, dtype: str, shape: ["*"], required: false, doc: "content ids of the files this one was made from"}
    - {name: synthetic_plan, dtype: str, required: false, kinds: [subjects, database], doc: "JSON of the generator's preset (every field) and seed, in a subjects file and a database written straight from it (--direct): what regenerates any subject's truth, such as the target expression an edit is scored against (1.3.0)"}
  groups:
    - name: specifications
      identity: false
      doc: Cached schema documents, so the file stays readable after the schema changes.
      groups:
        - name: gem3d
          doc: The gem3d schema, one dataset per version the file was written or migrated with.
          datasets:
            - {name: "{version}", dtype: str, shape: [], doc: "the schema document as JSON"}

    - name: model
      kinds: [subjects, database, model, edit]
      doc: >-
        The generic face model: one surface parameterisation at two resolutions that
        correspond exactly, its named feature points and rigid vertices. In a subjects file
        it is the generator's mean face; a database copies the generic model registration
        fitted; a model file copies its database's (the topology of its standard model).
      attributes:
        - {name: name, dtype: str, doc: model name and version}
      groups:
        - name: coarse
          doc: Coarse quad mesh, used for tracking, fitting and the expression manifold.
          datasets:
            - {name: vertices, dtype: float32, shape: [V, 3], units: mm, frame: head, finite: true, storage: mesh, doc: mean-face vertex positions}
            - {name: faces, dtype: int32, shape: [F, 4], index_into: V, storage: mesh, doc: quads as vertex indices, counter-clockwise seen from the front}
            - {name: uv, dtype: float32, shape: [V, 2], frame: uv, finite: true, storage: mesh, doc: texture coordinates}
        - name: dense
          doc: Dense quad mesh, used for synthesis; every coarse vertex is also a dense vertex.
          datasets:
            - {name: vertices, dtype: float32, shape: [Vd, 3], units: mm, frame: head, finite: true, storage: mesh, doc: mean-face vertex positions}
            - {name: faces, dtype: int32, shape: [Fd, 4], index_into: Vd, storage: mesh, doc: quads as vertex indices, counter-clockwise seen from the front}
            - {name: uv, dtype: float32, shape: [Vd, 2], frame: uv, finite: true, storage: mesh, doc: texture coordinates}
        - name: correspondence
          doc: The fixed map between the two resolutions.
          datasets:
            - {name: coarse_to_dense, dtype: int32, shape: [V], index_into: Vd, storage: mesh, doc: dense index of each coarse vertex}
            - {name: dense_parent, dtype: int32, shape: [Vd], index_into: F, storage: mesh, doc: coarse quad each dense vertex lies in}
            - {name: dense_bilinear, dtype: float32, shape: [Vd, 2], finite: true, storage: mesh, doc: "bilinear coordinates (s, t) in [0,1] of each dense vertex in its parent quad"}
        - name: feature_points
          doc: The named feature points tracked in the texture images (22 in the paper).
          datasets:
            - {name: names, dtype: str, shape: [L], storage: mesh, doc: "feature names, e.g. right_eye_inner (right = the subject's right)"}
            - {name: coarse_index, dtype: int32, shape: [L], index_into: V, storage: mesh, doc: coarse vertex of each feature point}
            - {name: dense_index, dtype: int32, shape: [L], index_into: Vd, storage: mesh, doc: dense vertex of each feature point}
        - name: rigid
          doc: Vertices expressions barely move (inner eye corners, nose bridge, forehead), for head pose and for fixing deformation transfer.
          datasets:
            - {name: coarse_index, dtype: int32, shape: [R], index_into: V, storage: mesh, doc: rigid coarse vertices}
            - {name: dense_index, dtype: int32, shape: [Rd], index_into: Vd, storage: mesh, doc: rigid dense vertices}
        - name: regions
          required: false
          doc: Named vertex sets (mouth, eyes, brows, ...) used by region-wise metrics.
          groups:
            - name: "{region}"
              doc: One named region.
              datasets:
                - {name: coarse_index, dtype: int32, shape: [Ri], index_into: V, storage: mesh, doc: coarse vertices of the region}
                - {name: dense_index, dtype: int32, shape: [Rid], index_into: Vd, storage: mesh, doc: dense vertices of the region}

    - name: standard
      kinds: [model]
      doc: >-
        The standard model (paper Sec. 4): the generalised-Procrustes mean of the training
        subjects' neutral meshes, in the first training subject's head frame, mm.
      attributes:
        - {name: pinned, dtype: str, doc: "feature point whose vertex deformation transfer holds at its undeformed position"}
      datasets:
        - {name: coarse, dtype: float32, shape: [V, 3], units: mm, frame: head, finite: true, storage: mesh, doc: standard coarse mesh}
        - {name: dense, dtype: float32, shape: [Vd, 3], units: mm, frame: head, finite: true, storage: mesh, doc: standard dense mesh}

    - name: training
      kinds: [model]
      doc: What the model was trained on, and how.
      attributes:
        - {name: database_content_id, dtype: str, doc: content id of the database trained on}
        - {name: parameters, dtype: str, doc: "every training parameter, as JSON (gem3d.tools.manifold.training.TrainingParams)"}
        - {name: split, dtype: str, required: false, doc: the database split the fold is taken from}
        - {name: fold, dtype: str, required: false, doc: the fold whose training subjects were used}
        - {name: solver, dtype: str, doc: "the sparse solver of deformation transfer (cholmod or splu)"}
      datasets:
        - {name: subjects, dtype: str, shape: [Ns], doc: training subject ids}
        - {name: held_out, dtype: str, shape: ["*"], doc: subjects of the database kept out of training}
        - {name: videos, dtype: str, shape: [Nv], doc: training video ids}
        - {name: video_expression, dtype: uint8, shape: [Nv], enum: expression, storage: small, doc: expression of each training video}
        - {name: video_frames, dtype: int64, shape: [Nv], storage: small, doc: native frames of each training video}

    - name: manifold
      kinds: [model]
      doc: >-
        The generalized expression manifold: each training video's coarse standard-model
        deformation vectors resampled to a common length (cubic spline), projected onto
        principal components, and embedded by Lipschitz embedding with geodesic distance to
        six reference sets, the apex frames of each expression (paper Sec. 4.2).
      attributes:
        - {name: n_neighbors, dtype: int64, doc: k of the neighbour graph and of out-of-sample embedding}
      datasets:
        - {name: pca_mean, dtype: float64, shape: [D], finite: true, storage: small, doc: mean deformation vector}
        - {name: pca_components, dtype: float64, shape: [Pc, D], finite: true, storage: small, doc: principal axes (rows)}
        - {name: points, dtype: float64, shape: [M, Pc], finite: true, storage: small, doc: training points in the principal space}
        - {name: embedding, dtype: float64, shape: [M, 6], finite: true, storage: small, doc: "Lipschitz embedding: geodesic distance to each reference set, in the fixed expression order"}
        - {name: reference, dtype: bool, shape: [M, 6], storage: small, doc: membership of each point in each expression's reference set}
        - {name: video, dtype: int32, shape: [M], index_into: Nv, storage: small, doc: training video of each point}
        - {name: frame, dtype: float32, shape: [M], finite: true, storage: small, doc: fractional frame of each point in its video}
        - {name: expression, dtype: uint8, shape: [M], enum: expression, storage: small, doc: expression of each point's video}
        - {name: intensity, dtype: float32, shape: [M], finite: true, storage: small, doc: expression intensity of each point (its video's labels, resampled)}
        - {name: cluster, dtype: int32, shape: [M], index_into: C, storage: small, doc: cluster of each point}

    - name: clusters
      kinds: [model]
      doc: >-
        The probabilistic model on the manifold (paper Sec. 5.1): K-means clusters of the
        embedded training points and the probability tables; expressions in the fixed order.
      datasets:
        - {name: centres, dtype: float64, shape: [C, 6], finite: true, storage: small, doc: cluster centres in the embedded space}
        - {name: sigma, dtype: float64, shape: [C], finite: true, storage: small, doc: "each cluster's spread sigma_c (RMS distance of its members to its centre)"}
        - {name: intensity, dtype: float64, shape: [C, 6], finite: true, storage: small, doc: each cluster's mean intensity of each expression}
        - {name: transition_counts, dtype: int64, shape: [C, C], storage: small, doc: "T[n1, n2]: consecutive native training frames in c_n1 then c_n2"}
        - {name: transition, dtype: float64, shape: [C, C], finite: true, storage: small, doc: "p(c_n2 | c_n1) at [n1, n2]"}
        - {name: cluster_given_expression, dtype: float64, shape: [6, C], finite: true, storage: small, doc: "p(c | S) at [S, c]"}
        - {name: expression_given_cluster, dtype: float64, shape: [C, 6], finite: true, storage: small, doc: "p(S | c) at [c, S]"}
        - {name: expression_prior, dtype: float64, shape: [6], finite: true, storage: small, doc: "p(S)"}
        - {name: expression_transition, dtype: float64, shape: [6, 6], finite: true, storage: small, doc: "p(S_t | S_t-1) at [S_t-1, S_t]"}

    - name: edit
      kinds: [edit]
      doc: The edited video (paper Sec. 5.3, Fig. 9), frame by frame.
      attributes:
        - {name: video, dtype: str, doc: the probe video's id in its database}
        - {name: subject, dtype: str, doc: the probe video's subject}
        - {name: database_content_id, dtype: str, doc: content id of the probe's database}
        - {name: model_content_id, dtype: str, doc: content id of the model file}
        - {name: mapping, dtype: str, doc: "the mapping function F as JSON (schemas/expression-map-1.json: mix, triggers, gamma)"}
        - {name: parameters, dtype: str, doc: "the editing parameters as JSON (blend, crossfade)"}
        - {name: meshes_only, dtype: bool, required: false, doc: "the edit's meshes without its images (an evaluation's edits, scored on the meshes; 1.3.0)"}
      datasets:
        - {name: dense, dtype: float32, shape: [Te, Vd, 3], units: mm, frame: camera, finite: true, storage: mesh, doc: edited dense meshes; frames no edit changed are the input's}
        - {name: image, dtype: uint8, shape: [Te, Hf, Wf, 3], frame: field_px, storage: image, optional_if: meshes_only, doc: "edited images: the subject's texture on the edited mesh over the input image"}
        - {name: fired, dtype: bool, shape: [Te], storage: small, doc: frames where F fired}
        - {name: changed, dtype: bool, shape: [Te], storage: small, doc: "frames that differ from the input (fired, or fading in or out)"}
        - {name: posterior, dtype: float64, shape: [Te, 6], finite: true, storage: small, doc: "p(S_t | I_0:t) of the input, fixed expression order"}
        - {name: target, dtype: float64, shape: [Te, 6], storage: small, doc: "q = F(p) where F fired, NaN elsewhere"}
        - {name: cluster, dtype: int32, shape: [Te], storage: small, doc: "the cluster whose p(S | c) is closest to q, -1 where F did not fire"}
        - {name: source_video, dtype: str, shape: [Te], doc: "the training video whose frame replaced this one, empty where F did not fire"}
        - {name: source_frame, dtype: int32, shape: [Te], storage: small, doc: "that video's frame, -1 where F did not fire"}

    - name: sessions
      kinds: [captures, database]
      doc: Capture sessions; each has the calibration of the rig it was recorded with.
      groups:
        - name: "{session}"
          doc: One capture session.
          attributes:
            - {name: date, dtype: str, doc: "session date, ISO 8601"}
            - {name: rig, dtype: str, doc: "rig name, e.g. 'gem3d simulator' or the lab's scanner"}
            - {name: simulated, dtype: bool, doc: true when the captures come from the simulator}
            - {name: description, dtype: str, required: false, doc: free text}
          groups:
            - name: calibration
              doc: Camera/projector calibration (OpenCV pinhole model with 5 distortion coefficients).
              groups:
                - name: camera
                  doc: The camera, for a full interlaced frame; one field has half the rows.
                  datasets:
                    - {name: matrix, dtype: float64, shape: [3, 3], units: px, finite: true, storage: small, doc: "intrinsic matrix K of the full frame"}
                    - {name: distortion, dtype: float64, shape: [5], finite: true, storage: small, doc: "k1, k2, p1, p2, k3"}
                    - {name: resolution, dtype: int32, shape: [2], units: px, storage: small, doc: "frame width and height (640, 480 for NTSC)"}
                  attributes:
                    - {name: field_rows, dtype: str, doc: "how field rows map to frame rows, e.g. 'field f row r = frame row 2r+f'"}
                - name: projector
                  doc: The projector.
                  datasets:
                    - {name: matrix, dtype: float64, shape: [3, 3], units: px, finite: true, storage: small, doc: intrinsic matrix}
                    - {name: distortion, dtype: float64, shape: [5], finite: true, storage: small, doc: "k1, k2, p1, p2, k3"}
                    - {name: resolution, dtype: int32, shape: [2], units: px, storage: small, doc: projector width and height}
                - name: projector_to_camera
                  doc: "Rigid transform X_camera = rotation @ X_projector + translation."
                  datasets:
                    - {name: rotation, dtype: float64, shape: [3, 3], finite: true, storage: small, doc: rotation matrix}
                    - {name: translation, dtype: float64, shape: [3], units: mm, finite: true, storage: small, doc: translation}
                - name: code
                  doc: The projected (b,s)-BCSL stripe code.
                  attributes:
                    - {name: n_colors, dtype: int64, doc: "b, number of colours (6: RGBCMY)"}
                    - {name: n_patterns, dtype: int64, doc: "s, number of patterns (2)"}
                    - {name: alphabet, dtype: str, doc: "colour letters in index order, e.g. RGBCMY"}
                    - {name: window_start, dtype: int64, doc: first stripe of the code the projector shows}
                    - {name: window_count, dtype: int64, doc: number of stripes the projector shows}
                    - {name: stripe_width_px, dtype: float64, units: projector_px, doc: stripe width}

    - name: subjects
      kinds: [subjects, captures, database]
      doc: The subjects, one group each, named by subject id.
      groups:
        - name: "{subject}"
          doc: One subject.
          attributes:
            - {name: sex, dtype: str, enum: sex, required: false, doc: the subject's sex}
            - {name: description, dtype: str, required: false, doc: free text}
          groups:
            - name: identity
              kinds: [subjects]
              doc: The generator's identity parameters of this subject.
              datasets:
                - {name: names, dtype: str, shape: [P], doc: parameter names}
                - {name: values, dtype: float32, shape: [P], finite: true, storage: small, doc: parameter values}
            - name: performance
              kinds: [subjects]
              doc: How this subject performs expressions.
              attributes:
                - {name: intensity_scale, dtype: float64, doc: overall expression intensity}
                - {name: asymmetry, dtype: float64, doc: "left-right asymmetry of action units, -1..1"}
              datasets:
                - {name: action_units, dtype: str, shape: [A], doc: action-unit names}
                - {name: gain, dtype: float32, shape: [A], finite: true, storage: small, doc: idiosyncratic amplitude of each action unit (0 = cannot perform)}
                - {name: styles, dtype: str, shape: [6], doc: "style performed for each expression, in the fixed expression order"}
            - name: texture
              kinds: [subjects]
              doc: Albedo texture in the model's uv space.
              datasets:
                - {name: albedo, dtype: uint8, shape: [Ht, Wt, 3], frame: uv, storage: image, doc: sRGB albedo image}
            - name: neutral
              kinds: [subjects, database]
              doc: >-
                The subject's neutral meshes in its head frame. In a database: the registered
                neutral frame with its pose removed; every later stage uses these same meshes.
              attributes:
                - {name: source, dtype: str, enum: neutral_source, kinds: [database], doc: "where the neutral frame comes from: its fit started from a neutral fitted by hand (annotated), from the neutral its subject's videos agreed on (consensus), from nothing but its own first frame (first_frame); the subject's Neutral folder of a scans folder, fitted and averaged over its frames, every video of the subject started from it (neutral_scan, 1.5.0); the generator's truth (generator)"}
                - {name: video, dtype: str, kinds: [database], doc: "video of the neutral frame (provenance: it may have been dropped since); for neutral_scan, the scans folder's SUBJECT/Neutral folder"}
                - {name: frame, dtype: int64, kinds: [database], doc: "frame index of the neutral frame (neutral_scan: the Neutral folder's frame whose pose and image it has)"}
                - {name: scanned, dtype: bool, required: false, kinds: [database], doc: "the neutral frame comes from a scanned video (its texture only where the scanner gave images)"}
              datasets:
                - {name: coarse, dtype: float32, shape: [V, 3], units: mm, frame: head, finite: true, storage: mesh, doc: neutral coarse mesh}
                - {name: dense, dtype: float32, shape: [Vd, 3], units: mm, frame: head, finite: true, storage: mesh, doc: neutral dense mesh}
                - {name: texture, dtype: uint8, shape: [Hf, Wf, 3], frame: field_px, kinds: [database], optional_if: scanned, storage: image, doc: texture image of the neutral frame}
                - {name: rotation, dtype: float32, shape: [3, 3], finite: true, kinds: [database], storage: small, doc: head pose of the neutral frame (head to camera)}
                - {name: translation, dtype: float32, shape: [3], units: mm, finite: true, kinds: [database], storage: small, doc: head position of the neutral frame (camera frame)}

    - name: videos
      kinds: [subjects, captures, database]
      doc: The videos, one group each, named by video id.
      groups:
        - name: "{video}"
          doc: One video of one subject.
          attributes:
            - {name: subject, dtype: str, ref: /subjects, doc: the subject performing}
            - {name: session, dtype: str, ref: /sessions, kinds: [captures, database], optional_if: scanned, doc: the capture session}
            - {name: expression, dtype: str, enum: expression, optional_if: labels_withheld, doc: the expression asked for (the first one of a transition)}
            - {name: kind, dtype: str, enum: video_kind, doc: "basic (neutral-apex-neutral), transition (neutral-A-B-neutral) or blend (A and B mixed)"}
            - {name: second_expression, dtype: str, enum: expression, required: false, doc: the second expression of a transition or blend}
            - {name: style, dtype: str, required: false, doc: "expression style, where known (e.g. closed_smile, open_laugh)"}
            - {name: fps, dtype: float64, units: Hz, doc: frame rate}
            - {name: labels_withheld, dtype: bool, required: false, kinds: [captures, database], doc: "true in a published hidden test split: expression, style, labels and ground truth removed"}
            - {name: direct, dtype: bool, required: false, kinds: [database], doc: "written straight from generator ground truth (gem3d synth --direct): no texture or range data"}
            - {name: scanned, dtype: bool, required: false, kinds: [database], doc: "registered from a folder of per-frame scans of another scanner (gem3d build SCANS): no session or raw fields"}
            - {name: scan_layout, dtype: str, enum: scan_layout, required: false, kinds: [database], doc: "what the scans came with: textured (texture images and a camera), landmarks (per-frame 3D feature points) or registered (meshes already in the generic model's topology)"}
            - {name: scan_folder, dtype: str, required: false, kinds: [database], doc: "the video's folder inside the scans folder, e.g. F001/Angry"}
            - {name: scan_units, dtype: str, enum: scan_units, required: false, kinds: [database], doc: "the unit of the scan files (gem3d build --units; the database holds mm): with camera/scan_rotation and scan_translation, what maps a fit back into the scan's own frame (1.4.0)"}
          datasets:
            # generator truth (subjects kind)
            - {name: coarse, dtype: float32, shape: [T, V, 3], units: mm, finite: true, storage: mesh, kinds: [subjects, database], doc: "coarse vertices per frame. subjects: head frame, local deformation without pose; database: registered, camera frame"}
            - {name: dense, dtype: float32, shape: [T, Vd, 3], units: mm, finite: true, storage: mesh, kinds: [subjects, database], doc: "dense vertices per frame, frames as for coarse"}
            # capture (captures kind; optional inside a database)
            - {name: raw_fields, dtype: uint8, shape: [T, 2, Hf, Wf, 3], frame: field_px, storage: image, kinds: [captures, database], required_in: [captures], doc: "raw camera fields per frame: [0] pattern, [1] its complement, each exposed 1/60 s"}
            - {name: dropped, dtype: bool, shape: [T], storage: small, kinds: [captures], required: false, doc: frames the capture lost (their fields are zero)}
            - {name: timestamps, dtype: float64, shape: [T], units: s, finite: true, storage: small, kinds: [captures, database], required: false, doc: frame times from the start of the video}
            # registered (database kind)
            - {name: texture, dtype: uint8, shape: [T, Hf, Wf, 3], frame: field_px, storage: image, kinds: [database], optional_if: [direct, scanned], doc: "texture per frame (sum of the two fields; a scanned video: the scanner's image)"}
            - {name: feature_points, dtype: float32, shape: [T, L, 2], units: px, frame: field_px, storage: mesh, kinds: [database], optional_if: scanned, doc: "tracked feature points per frame (NaN where lost)"}
            - {name: landmarks, dtype: float32, shape: [T, L, 3], units: mm, frame: camera, storage: mesh, kinds: [database], required: false, doc: "3D feature points per frame given with the scans (scan_layout landmarks), NaN where missing"}
          groups:
            - name: pose
              kinds: [subjects, database]
              doc: "Rigid head pose per frame: X = rotation @ X_head + translation. subjects: head to world; database: head to camera."
              datasets:
                - {name: rotation, dtype: float32, shape: [T, 3, 3], finite: true, storage: mesh, doc: rotation matrices}
                - {name: translation, dtype: float32, shape: [T, 3], units: mm, finite: true, storage: mesh, doc: translations}
            - name: action_units
              kinds: [subjects]
              doc: Generator action-unit activations per frame.
              datasets:
                - {name: names, dtype: str, shape: [A], doc: action-unit names}
                - {name: activation, dtype: float32, shape: [T, A], finite: true, storage: mesh, doc: activation of each action unit, 0..1}
            - name: labels
              kinds: [subjects, captures, database]
              required_in: [subjects, database]
              optional_if: labels_withheld
              doc: Per-frame expression labels.
              attributes:
                - {name: source, dtype: str, enum: label_source, doc: "annotated (by people), derived (from the deformation magnitude) or generator"}
                - {name: apex_frame, dtype: int64, doc: frame of the expression apex}
              datasets:
                - {name: intensity, dtype: float32, shape: [T], finite: true, storage: small, doc: "expression intensity, 0 neutral .. 1 apex"}
                - {name: expression_weights, dtype: float32, shape: [T, 6], finite: true, storage: small, required: false, doc: "per-frame intensity of each expression in the fixed order (transitions, blends)"}
            - name: range
              kinds: [database]
              optional_if: [direct, scanned]
              doc: "Range points of all frames as one ragged array: frame t owns points[offsets[t]:offsets[t+1]]."
              attributes:
                - {name: no_camera, dtype: bool, required: false, doc: "the points are the scans' vertices of a scanned video without a camera (scan_layout landmarks): in the scanner's frame, no pixels"}
              datasets:
                - {name: points, dtype: float32, shape: [N, 3], units: mm, frame: camera, finite: true, storage: ragged, doc: "triangulated points (a scanned video: its scans' vertices)"}
                - {name: pixels, dtype: float32, shape: [N, 2], units: px, frame: field_px, finite: true, storage: ragged, optional_if: no_camera, doc: image position of each point}
                - {name: offsets, dtype: int64, shape: ["T+1"], offsets_of: points, storage: small, doc: "start of each frame's points; offsets[0] = 0, offsets[T] = N"}
            - name: flags
              kinds: [database]
              doc: Per-frame validity.
              datasets:
                - {name: valid, dtype: bool, shape: [T], storage: small, doc: frame usable by later stages}
                - {name: reason, dtype: uint8, shape: [T], enum: frame_reason, storage: small, doc: reason code (see enums.frame_reason)}
            - name: camera
              kinds: [database]
              required: false
              doc: "The camera of a scanned video's texture images (OpenCV pinhole model, camera frame as the meshes): texture, range pixels and feature points refer to it."
              datasets:
                - {name: matrix, dtype: float64, shape: [3, 3], units: px, finite: true, storage: small, doc: intrinsic matrix K}
                - {name: distortion, dtype: float64, shape: [5], finite: true, storage: small, doc: "k1, k2, p1, p2, k3"}
                - {name: resolution, dtype: int32, shape: [2], units: px, storage: small, doc: "image width and height"}
                - {name: scan_rotation, dtype: float64, shape: [3, 3], finite: true, storage: small, required: false, doc: "the rotation from the scans' own frame (the coordinates of their files, in mm) to the camera frame: X_camera = scan_rotation @ X_scan + scan_translation, as camera.json gave it (1.4.0)"}
                - {name: scan_translation, dtype: float64, shape: [3], units: mm, finite: true, storage: small, required: false, doc: "the translation of that transform (1.4.0)"}
            - name: residuals
              kinds: [database]
              required: false
              doc: >-
                A scanned video's fit against its own scans and landmarks, per frame: fit quality
                without ground truth (1.4.0). Distances go from each fitted vertex to the scan's
                surface (point to triangle); a vertex whose nearest scan vertex is on the scan's
                border (over a hole, past its edge) is not measured. NaN where a frame has no
                scan (or no landmark); bridged and flagged frames are measured against their scan
                all the same. Only the textured and landmarks layouts have them (a registered
                scan is the fit).
              datasets:
                - {name: dense_to_scan_median, dtype: float32, shape: [T], units: mm, storage: small, doc: median distance of the measured dense vertices to the scan}
                - {name: dense_to_scan_p95, dtype: float32, shape: [T], units: mm, storage: small, doc: their 95th percentile}
                - {name: dense_to_scan_on_scan, dtype: float32, shape: [T], storage: small, doc: "share of the dense vertices measured (0..1): how much of the mesh has scan under it"}
                - {name: coarse_to_scan_median, dtype: float32, shape: [T], units: mm, storage: small, doc: "median distance of the measured coarse vertices to the scan (the vertices, not the coarse quads' surface, whose 19 mm spans cut the skin's curvature)"}
                - {name: coarse_to_scan_p95, dtype: float32, shape: [T], units: mm, storage: small, doc: their 95th percentile}
                - {name: coarse_to_scan_on_scan, dtype: float32, shape: [T], storage: small, doc: share of the coarse vertices measured (0..1)}
                - {name: landmarks_median, dtype: float32, shape: [T], units: mm, storage: small, required: false, doc: "median distance of the landmarks given with the scans to their dense feature vertices (scan_layout landmarks)"}
                - {name: landmarks_max, dtype: float32, shape: [T], units: mm, storage: small, required: false, doc: their largest}
            - name: annotation
              kinds: [captures]
              doc: Hand annotation of the first frame (the paper fits the first frame by hand).
              attributes:
                - {name: frame, dtype: int64, doc: annotated frame index}
                - {name: source, dtype: str, doc: "who annotated: 'hand' or 'simulated hand annotation'"}
              datasets:
                - {name: names, dtype: str, shape: [L], doc: feature point names}
                - {name: feature_points, dtype: float32, shape: [L, 2], units: px, frame: field_px, finite: true, storage: small, doc: feature point positions}
            - name: ground_truth
              kinds: [captures, database]
              required: false
              identity: false
              doc: >-
                A copy of the generator's truth, for evaluation only: no stage reads it, and
                it is left out of the content id so deleting it changes nothing downstream.
              datasets:
                - {name: coarse, dtype: float32, shape: [T, V, 3], units: mm, frame: head, finite: true, storage: mesh, doc: true coarse vertices, local deformation without pose}
                - {name: dense, dtype: float32, shape: [T, Vd, 3], units: mm, frame: head, finite: true, storage: mesh, doc: true dense vertices, local deformation without pose}
                - {name: rotation, dtype: float32, shape: [T, 3, 3], finite: true, storage: mesh, doc: true head pose, head to camera}
                - {name: translation, dtype: float32, shape: [T, 3], units: mm, frame: camera, finite: true, storage: mesh, doc: true head position}
                - {name: intensity, dtype: float32, shape: [T], finite: true, storage: small, doc: true expression intensity}
                - {name: feature_points, dtype: float32, shape: [T, L, 2], units: px, frame: field_px, storage: mesh, required: false, doc: true feature point image positions}

    - name: splits
      kinds: [database]
      doc: Named subject splits for evaluation protocols.
      groups:
        - name: "{split}"
          doc: One split, as one or more folds (a holdout split has one).
          attributes:
            - {name: type, dtype: str, enum: split_type, doc: how the folds were made}
            - {name: seed, dtype: int64, required: false, doc: seed of a random split}
            - {name: description, dtype: str, required: false, doc: free text}
          groups:
            - name: "{fold}"
              doc: One fold.
              datasets:
                - {name: train, dtype: str, shape: ["*"], ref: /subjects, doc: training subject ids}
                - {name: test, dtype: str, shape: ["*"], ref: /subjects, doc: test subject ids}

storage:
  mesh: {chunk: frame, compression: gzip, fletcher32: true}
  small: {chunk: frame, compression: gzip, fletcher32: true}
  ragged: {chunk: rows, compression: gzip, fletcher32: true}
  image: {chunk: frame, compression: none, fletcher32: true}
