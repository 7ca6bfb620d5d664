"""What a run writes: the summary (``summary.json``), the plots, the output folder.

Every plot takes a result and an optional Axes and never calls ``plt.show()``.
"""
