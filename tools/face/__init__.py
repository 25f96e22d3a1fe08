"""The generic face model and what every stage shares about a face.

Takes nothing; gives the quad topology at two resolutions (268 coarse and 4856 dense
vertices, paper Sec. 3.2), the 22 feature points, the rigid vertices and regions, the mean
neutral face, rigid alignment and head pose, where the head sits before the camera, and the
software renderer that draws meshes and pictures over textures.
"""
