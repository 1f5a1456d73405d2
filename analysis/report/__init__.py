"""The analyst's report: figure-of-merit contours, tables and computed conclusions, built into HTML and Markdown."""
