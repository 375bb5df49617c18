"""The checks of ``meii-model validate``, one module per kind; each has ``run(ctx)``.

They run in this order (:data:`ORDER`): hashes, load, poses, closures, assembly, inertia,
dynamics, coordinates, friction, mirror, moco.
"""

ORDER = ("hashes", "load", "poses", "closures", "assembly", "inertia", "dynamics", "coordinates",
         "friction", "mirror", "moco")  # fmt: skip
