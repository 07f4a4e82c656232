"""An example of a lab's own controller node (issue 36), outside the toolkit's code."""
