"""mtgnav: learned, mapless trajectory generation (MTG) for outdoor robots.

The package folders follow the pipeline: ``world`` (maps, procedural campuses, 3D scenes),
``sensors`` (VLP-16 lidar, odometry, robot driving), ``groundtruth`` (targets, shortest paths,
minimal covering sets), ``data`` (datasets on disk), ``models``, ``training``, ``evaluation``,
``planning`` and a thin ``cli``.
"""

__version__ = "0.1.0"
