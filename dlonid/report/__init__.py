"""Figures and (later) the HTML report: everything that draws."""
