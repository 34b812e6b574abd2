"""Expert demonstrations (paper section 5.2): JSON files, one per trajectory (``docs/demos.md``).

``Demo`` / ``Sample`` are the in-memory form (``demo.arrays()``, ``demo.observations()``);
``write_demo`` writes atomically, ``load_demo`` / ``load_demo_dir`` validate. The ROS bag
importer is :mod:`expertnav.method.demos.rosbag`, the folder summary :mod:`expertnav.method.demos.stats`.
"""

from expertnav.method.demos.io import atomic_write, atomic_write_text, demo_files, load_demo, load_demo_dir, write_demo
from expertnav.method.demos.schema import (
    SCHEMA_VERSION,
    SOURCES,
    Demo,
    DemoError,
    Sample,
    layout_obstacles,
    obstacle_to_mapping,
    observations_from_arrays,
    validate_demo_dict,
    wrap_angle,
)

__all__ = [
    "SCHEMA_VERSION", "SOURCES", "Demo", "DemoError", "Sample", "atomic_write", "atomic_write_text", "demo_files",
    "layout_obstacles", "load_demo", "load_demo_dir", "obstacle_to_mapping", "observations_from_arrays",
    "validate_demo_dict", "wrap_angle", "write_demo",
]
