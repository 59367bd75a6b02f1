"""Layer 7: figures, findings and the HTML/Markdown report."""
