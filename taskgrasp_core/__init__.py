"""taskgrasp core: payload types, hook specifications, plugin discovery and the trial pipeline.

Plugins import the hook marker from here::

    from taskgrasp_core import hookimpl
"""

from taskgrasp_core.hookspecs import hookimpl

__all__ = ["hookimpl"]
__version__ = "0.1.0"
