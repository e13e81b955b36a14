"""Figures by topic; they draw and return a figure, they never write files."""
