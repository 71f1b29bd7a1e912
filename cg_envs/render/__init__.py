"""Pure-numpy renderers of the two benchmarks, and the human-mode window.

``render_aii`` and ``render_hct`` return ``(H, W, 3) uint8`` frames (legends in their modules' docstrings);
``raster`` holds the drawing primitives; ``human`` shows frames in a matplotlib window, importing matplotlib
only when called, so importing this package pulls in numpy alone.
"""

from cg_envs.render.aii_render import render_aii
from cg_envs.render.hct_render import render_hct
from cg_envs.render.human import close_window, show_frame

__all__ = ["close_window", "render_aii", "render_hct", "show_frame"]
