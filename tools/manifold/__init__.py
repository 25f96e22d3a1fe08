"""The generalized expression manifold: every training video's deformation on one face.

Takes a database's training subjects; gives a `model` file (paper Sec. 4 and 5.1): the
standard model (the training subjects' average neutral face), each training frame's local
deformation transferred onto it with a temporal constraint, resampled to a common duration,
embedded by Lipschitz embedding with geodesic distance on six apex reference sets, and the
probabilistic model on that manifold (clusters, their transitions, and the expression
priors).
"""
