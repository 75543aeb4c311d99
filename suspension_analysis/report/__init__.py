"""Offline report: a bag in, ``report.html`` + ``results.csv`` + ``summary.json`` + ``results_bag/`` out.

``analysis`` runs the pipeline on a bag and finds the laps, ``plots`` builds the interactive figures
(plotly.js specifications from numpy), ``html`` lays the page out, ``outputs`` writes the files,
``cli`` is ``bag_to_report``.
"""
