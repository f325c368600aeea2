"""Write and read the tuned-parameter TOML files of ``helix-cosim tune``.

The format has one writer and one reader, in :mod:`helix_cosim.contracts` (shared with the
scenario loader and ``build-fmus --parameters``): supported values are float, int, bool, str,
lists of those, and nested tables (dicts); tables are written in the order given, nested dicts
become ``[parent.child]`` metadata sub-tables after the parent's plain keys, and ``units`` map
``"table.key"`` to a trailing ``# unit`` comment. This module keeps the tuning package's names
for them.
"""

from __future__ import annotations

from helix_cosim.contracts import read_parameter_file, write_parameter_file

#: write ``tables`` (section -> table) to a tuned-parameter file; see
#: :func:`helix_cosim.contracts.write_parameter_file`
write_parameter_toml = write_parameter_file
#: read a tuned-parameter file (ValueError naming the file); see
#: :func:`helix_cosim.contracts.read_parameter_file`
read_parameter_toml = read_parameter_file

__all__ = ["read_parameter_toml", "write_parameter_toml"]
