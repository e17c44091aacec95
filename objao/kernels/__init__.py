"""Numba kernels on scalars and small arrays, no objects: form factors
(:mod:`.form_factors`), hemisphere cells and the far-field deposits
(:mod:`.cells`), exact polygons' deposits (:mod:`.polygon_cells`), the cells'
layout (:mod:`.layout`), far-field node terms (:mod:`.far_field`)."""
from .cells import (SPREAD_POINTS, SPREAD_REACH, _disc_cells, cell_capacity, cell_directions,
                    deposit_direction, deposit_disc, deposit_disc_axes, diamond_angle, disc_cell,
                    frame_image_axes, image_axes, open_moment, one_ring_limit, ring1_point,
                    round_axes, spread_cell, spread_layout, spread_point, spread_rings,
                    lay_point, splat_point, SPLAT_FROM, TINY_SHARE, tiny_value)
from .layout import (ONE_PART_LAYOUT, RINGS, SECTORS, CellLayout, auto_cell_layout,
                     auto_element_eps, auto_splat, cell_layout)
from .polygon_cells import (GRID_SCRATCH, _MAX_SPLIT, _cone_deposit, deposit_polygon,
                            deposit_wide_polygon, polygon_image, split_scratch_size)
from .far_field import (FLAT_SHARE_SCALE, SH_CLAMPED_COSINE, SH_COEFFICIENTS,
                        add_clamped_cosine_sh, flat_share, node_projected_area,
                        node_term_coefficients, projected_area_from, sh_basis,
                        sh_projected_area)
from .form_factors import (FALLOFF_NONE, FALLOFF_QUADRATIC, FALLOFF_STEP, INV_TWO_PI,
                           atan2_branchless, atan2_nonnegative,
                           clip_triangle_to_hemisphere, disc_form_factor, falloff_weight,
                           orthonormal_basis, point_form_factor, polygon_form_factor,
                           solid_angle_terms, triangle_form_factor,
                           triangle_solid_angle)

__all__ = ["clip_triangle_to_hemisphere", "polygon_form_factor", "triangle_form_factor",
           "point_form_factor", "disc_form_factor", "falloff_weight", "orthonormal_basis",
           "triangle_solid_angle", "solid_angle_terms", "atan2_nonnegative", "atan2_branchless", "FALLOFF_NONE", "FALLOFF_STEP", "FALLOFF_QUADRATIC",
           "cell_capacity", "cell_directions", "cell_layout", "CellLayout", "open_moment",
           "split_scratch_size", "spread_rings", "spread_point", "spread_layout", "disc_cell",
           "diamond_angle",
           "deposit_direction", "deposit_disc", "deposit_disc_axes", "image_axes",
           "frame_image_axes", "round_axes", "deposit_polygon", "polygon_image",
           "deposit_wide_polygon", "spread_cell", "RINGS", "SECTORS",
           "SPREAD_POINTS", "SPREAD_REACH", "TINY_SHARE", "tiny_value", "splat_point", "lay_point",
           "SPLAT_FROM", "ONE_PART_LAYOUT", "auto_cell_layout", "auto_splat", "auto_element_eps",
           "sh_basis", "add_clamped_cosine_sh", "sh_projected_area", "node_projected_area",
           "flat_share", "node_term_coefficients", "projected_area_from", "SH_CLAMPED_COSINE",
           "SH_COEFFICIENTS", "FLAT_SHARE_SCALE", "one_ring_limit", "ring1_point", "INV_TWO_PI",
           "GRID_SCRATCH", "_MAX_SPLIT", "_cone_deposit", "_disc_cells"]
