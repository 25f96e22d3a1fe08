"""Building a database: every video of a source registered and assembled into one file.

Takes a `captures` file or a scan folder; gives a `database` file (paper Sec. 3, the 3D
expression database). Holds the sources, the subjects' neutrals from their Neutral scans
folders and their consensus neutrals, shards (one registered video each, for resuming), the
worker pool and the Dask option, and the build.
"""
