"""Expression editing: a probe video's expression replaced by a mapping function's.

Takes a model file, a probe video and a mapping function F of the six expression
likelihoods; gives the edited dense meshes and images (paper Sec. 5.3, Eq. 7).
"""
