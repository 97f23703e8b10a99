"""Subcommands beyond ``scenes`` and ``run``: each module here defines ``register(subparsers)``.

Command modules must import heavy dependencies (mujoco, cv2, rerun, dask) inside their
handlers, not at module level, so ``coilbench --help`` stays fast and works without them.
"""
