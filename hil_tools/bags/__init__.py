"""The bags: reading a run's rosbag (MCAP) into columns, scanning and reindexing damaged or
unindexed bags, and the MATLAB export.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from hil_tools import exports

if TYPE_CHECKING:
    from .bagio import BagData as BagData
    from .bagio import decode_columns as decode_columns
    from .bagio import loop_codecs as loop_codecs
    from .bagio import read_topics as read_topics
    from .bagio import tick_report as tick_report
    from .bagscan import BagError as BagError
    from .bagscan import BagReport as BagReport
    from .bagscan import bag_files as bag_files
    from .bagscan import bag_info as bag_info
    from .bagscan import scan_bag as scan_bag
    from .matexport import MatExportError as MatExportError
    from .matexport import write_mat as write_mat
    from .reindex import reindex as reindex

#: name -> the module that defines it (imported when first asked for: a process that
#: needs one module does not pay for the others)
_WHERE = {
    "BagData": "bagio",
    "read_topics": "bagio",
    "tick_report": "bagio",
    "decode_columns": "bagio",
    "loop_codecs": "bagio",
    "BagError": "bagscan",
    "BagReport": "bagscan",
    "bag_info": "bagscan",
    "bag_files": "bagscan",
    "scan_bag": "bagscan",
    "MatExportError": "matexport",
    "write_mat": "matexport",
    "reindex": "reindex",
}
__all__ = sorted(_WHERE)


__getattr__ = exports(__name__, _WHERE)
