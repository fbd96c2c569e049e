"""ltplan: vehicle-aware NMPC motion planning (Ahmed & Shim), with an 8-DOF vehicle model.

Main entry points: :func:`ltplan.vehicle.load_vehicle`, :func:`ltplan.models.build_model`, and the
``ltplan`` command line (``ltplan --help``).
"""

__version__ = "0.1.0"
