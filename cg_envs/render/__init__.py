"""Renderers of the two benchmarks (drawn with Pillow), their shared palette, and the human-mode window.

``render_aii`` and ``render_hct`` return ``(H, W, 3) uint8`` frames with a legend in the frame (colours
and layout in their modules' docstrings); ``palette`` holds every colour, shared with the Cooperation Graph
pictures of ``cg_agent``; ``canvas`` the Pillow drawing helpers; ``human`` shows frames in a matplotlib
window. Pillow and matplotlib are imported only when a frame is drawn or shown, so importing this package
pulls in numpy alone.
"""

from cg_envs.render.aii_render import render_aii
from cg_envs.render.hct_render import render_hct
from cg_envs.render.human import close_window, show_frame

__all__ = ["close_window", "render_aii", "render_hct", "show_frame"]
