"""Writers: each translates a :class:`meii_model.model.RobotModel` into one file format.

Every writer module has the same entry point::

    write(model: RobotModel, out_dir: Path, options: WriteOptions) -> list[Path]

and builds its XML with lxml, formatting numbers with :func:`fmt` and writing with
:func:`xml_bytes` / :func:`write_file`, so that the same model always gives the same bytes.
"""

from meii_model.writers._format import WriteOptions, fmt, fmt_vec, write_file, xml_bytes

__all__ = ["WriteOptions", "fmt", "fmt_vec", "write_file", "xml_bytes"]
