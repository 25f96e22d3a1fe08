"""Synthetic subjects with exact ground truth: the embedded default data.

Takes a preset and a seed; gives identities, action units, expressions in several styles,
each subject's performance, timelines, albedo textures, the `subjects` file (or a `database`
straight from truth), realism figures, the contact sheet, and simulated scans of other
scanners. Stands in for the capture sessions of paper Sec. 3 and 6.
"""
