"""The pipeline's stages, each run as a graph of node processes driven over ROS like a user would
(``nao-cpg <stage>``); each reads and writes one output folder."""


class StageError(RuntimeError):
    """A stage could not do its job; the message says why (and where the node logs are)."""
