"""Stage 5 of the pipeline: statistics over directions and agglomerates (paper, Section 4).

``directions``        directions evenly spread on the half sphere
``mark_correlation``  the paper's kernel estimator of the mark correlation function
``paired``            ratios of paired runs (same agglomerate and direction, two settings)
``summary``           means per agglomerate, relative breakage energy statistics (Table 3)
``figures``           Figures 5-8 and Table 3
"""

from wrapper.statistics.directions import angular_distance, directions, spread_order
from wrapper.statistics.mark_correlation import default_bandwidth, mark_correlation, mark_permutation_test
from wrapper.statistics.paired import paired_interval, paired_ratio, tolerance_verdict
from wrapper.statistics.summary import agglomerate_means, relative_energy_statistics

__all__ = [
    "agglomerate_means",
    "angular_distance",
    "default_bandwidth",
    "directions",
    "mark_correlation",
    "mark_permutation_test",
    "paired_interval",
    "paired_ratio",
    "relative_energy_statistics",
    "spread_order",
    "tolerance_verdict",
]
