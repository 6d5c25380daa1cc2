"""The paper's numbers (``core.paper``: ``medoe/data/paper.yaml``), under the name the analyses import."""

from ..core.paper import TABLE1_ROWS, paper_data, table1  # noqa: F401
