"""Expression recognition: the posterior over the six expressions along a probe video.

Takes a model file and a probe video of a subject not in training (its local deformation,
relative to its subject's neutral in its database); gives ``p(S_t | I_0:t)`` frame by frame,
streaming or for a whole video (paper Sec. 5.2, Eqs. 5-6).
"""
