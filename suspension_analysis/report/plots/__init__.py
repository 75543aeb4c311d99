"""The report's interactive figures (plotly.js specifications built from numpy): :mod:`.base` holds the
figure type, the helpers and the page code that draws them."""
