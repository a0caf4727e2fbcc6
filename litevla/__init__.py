"""LiteVLA: vision-language-action control for CPU-bound edge robots.

The core package imports without ROS 2, llama-cpp or a display; heavy backends are
imported inside the functions that use them.
"""

__version__ = "0.1.0"
