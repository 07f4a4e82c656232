"""A lab's own controllers for airspring-hil, outside the toolkit (an example, issue 36)."""

from .groundhook import Groundhook

__all__ = ["Groundhook"]
