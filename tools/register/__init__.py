"""Registration: range data and texture of one video to fitted meshes, pose and labels.

Takes a decoded captured video or a folder of another scanner's scans; gives its coarse and
dense meshes per frame, the 22 tracked feature points, the rigid head pose apart from the
local deformation, and the labels (paper Sec. 3.2). Holds range surfaces, feature and skin
tracking, optical flow, the lips, the neutral shape model, hand annotations, and the
per-video registration of captures and of scans.
"""
