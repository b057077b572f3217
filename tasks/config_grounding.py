"""Settings of the 3D grounding stages: ``lift_clouds``, ``footprint`` and ``place_object``.

Sections of ``tasks.config.PipelineConfig`` (which holds them under those names); apart from the image
stages' sections for their length. Every field is documented by the docstring below it.
"""

from __future__ import annotations

from typing import Literal

from pydantic import Field

from tasks.config_io import Section

__all__ = ["LiftCloudsConfig", "FootprintConfig", "PlaceObjectConfig"]


class LiftCloudsConfig(Section):
    obj_voxel_m: float = Field(0.005, gt=0)
    """Voxel size of P_obj and P_obj_gen, metres."""
    world_voxel_m: float = Field(0.01, gt=0)
    """Voxel size of P_world, metres."""
    obj_erode_px: int = Field(0, ge=0)
    """Object-view mask erosion, pixels (edge pixels mix object and background depth)."""
    veil_max_angle_deg: float = Field(75.0, ge=0, lt=90)
    """Object-view depth pixels whose point and a neighbour's lie within 90 minus this many degrees of the camera
    ray are dropped, the farther of the two (``lift_clouds.drop_veil``: flying pixels and the background's depth
    under a misregistered outline); the fill above then extends the object's own surface there. With the true
    goal mask and depth, the realistic seed-0 grounding error was 1.52 cm mean with the sensor's object view and
    0.78 cm with a clean one (``tasks.bench.error_budget``), across the line of sight 0.93 -> 0.30 cm RMS.
    Re-run from lift_clouds on the same 55 placements (grounding error, gross one left out): 0 (off) 1.856 cm
    mean, 70 degrees 1.035, 80 1.059 (median 1.585 -> 0.752 / 0.760). Applied to the scene view as well
    (75 degrees) it measured 1.107 (median 0.694): not kept. 0 disables."""
    obj_fill_px: int = Field(3, ge=0)
    """Object-view depth holes under the object mask (the sensor's dropout along a depth edge) are filled
    from the object's own valid depth within this many pixels, as the plane through it
    (``lift_clouds.fill_mask_edge``): else the cloud's far edge, from the object camera, falls short of the
    object's, and so do its rectangle, hull and box. Mean over the realistic seed-0 object views, the
    cleaned cloud's far edge against the true one: blue box -10.3 -> -6.1 mm, cereal box -15.2 -> -6.8
    (-2.4 and -4.6 with ``readmit_factor``). Grounding error mean, re-run on stored inputs, 0 -> 3: seed 0
    0.7366 -> 0.7376 cm, seed 1 0.6960 -> 0.7320 (boxes better, round objects worse); with
    ``readmit_factor`` 1.2: 0.7282 and 0.6873. 0 disables."""
    obj_fill_max_residual_m: float = Field(0.002, gt=0)
    """... only where that depth lies within this of its plane, RMS metres (not across a depth edge inside
    the mask). Without it, seed-0 t073's grey tray was placed 1.58 cm off instead of 0.31."""
    gen_erode_px: int = Field(0, ge=0)
    """Goal mask erosion for P_obj_gen, pixels (0: the footprint needs the outline: the lowest points, the
    tops of thin parts such as an L-bracket's upright seen edge-on)."""
    gen_core_erode_px: int = Field(2, ge=0)
    """Goal mask erosion for P_obj_gen_core, pixels: monocular depth is blurred across the object's edges,
    so the outer pixels take depth from the background behind and pull the cloud away from the camera (on
    the seed-0 realistic goal images the outer 2 px were 2.1 % deeper than the truth at the median, the
    interior 0.1 %)."""
    unchanged_depth_m: float = Field(0.015, ge=0)
    """A goal-mask pixel whose aligned goal depth is not in front of the scene depth by more than this shows
    the scene's own surface, unchanged (a support or neighbour the editor recoloured or shaded, a cast
    shadow), or something behind it, not an object placed in front of it (a placed object hides the scene);
    thick parts of such pixels at the mask's outline are dropped before lifting
    (``segment_goal.drop_outline_parts``). On the seed-0 realistic goal images 7 % of the object's
    pixels and 64 % of the mask's pixels beyond the object were within 1.5 cm. 0 disables, metres."""
    unchanged_fill_px: int = Field(3, ge=0)
    """For that test, a hole in the scene depth (a sensor's dropout on a glossy lid or along a depth edge) takes
    the median of the valid scene depth within this many pixels: else the holes cut the scene's surface into
    specks too thin to be dropped (a can's lid in front of the placed ring, seed-0 t019). 0 disables."""
    grow_front_m: float = Field(0.05, ge=0)
    """The goal mask grows into the parts beside it where the aligned goal depth stands this far in front of
    the scene depth (``lift_clouds.grow_in_front``): a part of the placed object the colour test missed (seed-1
    t018's L-bracket upright, read as a shadow: its footprint refusal becomes a placement, grounding error
    1.37 cm). Re-run on the stored inputs, off -> 0.05: placed and in the region realistic seed 0 83 / 80 ->
    83 / 80 (grounding mean 0.7674 -> 0.7685), seed 1 31 / 31 -> 32 / 32, hard 60 / 52 -> 60 / 52 (1.8263 ->
    1.8234). Only applied where the aligned depth is credible (``unchanged_max_residual_m``). 0 disables,
    metres."""
    grow_front_px: int = Field(15, ge=1)
    """How far beside the goal mask ``grow_front_m`` looks, pixels."""
    grow_front_rounds: int = Field(3, ge=1)
    """Rounds of that growth, each looking ``grow_front_px`` beside the mask grown so far: a long missed
    part (seed-1 t032: the mask held a spray can's red cap, its grey body read as shadow reaches well
    below) is taken to its foot, whose lowest points are the contact. Re-run on the stored inputs, 1 -> 3:
    placed and in the region seed 1 32 / 32 -> 33 / 33 (grounding mean 0.8341 -> 0.8286; t032 0.42 cm, t018
    1.37 -> 1.61), realistic seed 0 84 / 81 and hard 61 / 53 unchanged, no task there changed."""
    occluder_band_px: int = Field(6, ge=0)
    """P_obj_gen's points within this many pixels of an occluder are flagged (``Clouds.gen_occluded``): a
    part outside the goal mask nearer than the object and standing above its lowest points; the footprint's
    height test leaves them out of a too-tall reading (seed-0 t019's ring behind a can read 2.03 times its
    height, 1.21 without them). Re-run on the stored inputs, 0 -> 6: placed and in the region realistic
    seed 0 83 / 80 -> 84 / 81 (grounding mean 0.7685 -> 0.7636; t019 0.35 cm), seed 1 32 / 32 unchanged,
    hard 60 / 52 -> 61 / 53 (1.8234 -> 1.8291; its t019 2.17 cm); no other task changed. 0 disables."""
    occluder_depth_m: float = Field(0.03, gt=0)
    """An occluder's aligned goal depth is nearer than the object's median depth by more than this, metres ..."""
    occluder_height_m: float = Field(0.02, ge=0)
    """... and its point stands more than this above the object's lowest points (the support in front of
    the object is nearer too, but at its foot), metres."""
    unchanged_min_radius_px: float = Field(4.5, gt=0)
    """Only parts holding a disc of this radius are dropped: the object's own pixels along its base, where
    it meets the support, are within ``unchanged_depth_m`` too, but as a thin band."""
    unchanged_min_kept: float = Field(0.6, gt=0, le=1)
    """The depth test is not applied when it would leave less than this fraction of the mask: a flat or far
    object stands out little from its background, and the test then says more about the depth than the mask
    (on seed 0 the drops that helped took 7-35 % of the mask, those that hurt 62-75 %)."""
    unchanged_max_residual_m: float = Field(0.035, gt=0)
    """The depth test is applied only when the aligned depth agrees with the scene depth this well where
    nothing changed (``AlignedDepth.residual_median_m``): seed-0 realistic 1.6-2.9 cm (10th-90th percentile),
    hard 4.0-6.9 cm, where the test dropped parts of two objects."""
    sor_neighbors: int = Field(20, ge=2)
    """Statistical outlier removal: neighbours considered."""
    sor_std_ratio: float = Field(2.0, gt=0)
    """Statistical outlier removal: points beyond mean + this many std of neighbour distance go."""
    radius_factor: float = Field(3.0, gt=0)
    """Radius outlier removal of the object clouds: radius = this times the point spacing (the larger of
    the voxel size and the median nearest-neighbour distance)."""
    radius_min_points: int = Field(3, ge=1)
    """Radius outlier removal: neighbours needed within the radius."""
    dbscan_factor: float = Field(3.0, gt=0)
    """DBSCAN eps = this times the point spacing; the largest cluster of each object cloud is kept."""
    readmit_factor: float = Field(1.2, ge=0)
    """After the filters, ``P_obj`` takes back the points they dropped within this times the point spacing of
    what they kept: the statistical filter also takes a surface's boundary, the edges and corners of a box
    (realistic seed 0: 2-6 mm off its far edge). Not the goal clouds: the monocular depth at their outline
    is blurred (see ``gen_core_erode_px``). Re-run on stored inputs with ``obj_fill_px`` 3, 0 -> 1.2:
    grounding error mean seed 0 0.7376 -> 0.7282 cm (in the region 82 -> 83 of 85), seed 1 0.7320 ->
    0.6873. 0 disables."""
    normal_radius_factor: float = Field(3.0, gt=0)
    """Normals of P_world from neighbours within this times the world voxel size."""
    min_points: int = Field(20, ge=1)
    """An object cloud with fewer points after filtering: SegmentationFailed."""
    base_min_gap_m: float = Field(0.015, ge=0)
    """When the object cloud's lowest points (2nd percentile) hover more than this above the stand the
    object view shows under its mask, the unseen lower part is completed down to the stand
    (tasks/object_base.py; a real sensor loses the depth of dark, shiny and textureless parts). 0: off."""


class FootprintConfig(Section):
    contact_band_m: float = Field(0.015, gt=0)
    """Points of P_obj_gen within this above its lowest point (1st percentile of z) are contact candidates."""
    low_percentile: float = Field(1.0, ge=0, lt=50)
    """Percentile of P_obj_gen's z taken as its lowest point (robust to stray points)."""
    search_xy_m: float = Field(0.04, gt=0)
    """Support points lie within this horizontal distance of a candidate, metres."""
    search_dz_m: float = Field(0.04, gt=0)
    """... and within this vertical distance of it, metres."""
    normal_tol_deg: float = Field(25.0, gt=0, le=90)
    """Support points' normals lie within this angle of world +z, degrees."""
    plane_dist_m: float = Field(0.006, gt=0)
    """Inlier distance of the support-plane fit, metres."""
    min_tilted_support_points: int = Field(20, ge=0)
    """A support plane fitted tilted from level through fewer inliers than this is taken level instead, at
    their median height (``fit_plane_robust``; 0: any fit stands)."""
    hull_margin_m: float = Field(0.0, ge=0)
    """The dense footprint is the support under P_obj_gen's xy hull grown by this, metres."""
    min_support_points: int = Field(5, ge=3)
    """Fewer matched support points than this: NoSupportFound."""
    max_depth_rescale: float = Field(1.25, ge=1.0, le=2.0)
    """When no candidate finds a support, P_obj_gen may be rescaled about the scene camera by a factor in
    [1/this, this] onto a support height (the monocular depth's scale error near the object); 1 disables."""
    grazing_view_deg: float = Field(10.0, ge=0, le=30)
    """When nothing matches and the scene camera looks at the candidates' height at less than this elevation
    (or from below), an up-facing support there is seen edge-on (few or no points in P_world) and the
    depth rescale is ill-posed (the rays run along the support): the candidates themselves give the
    support plane; a depth error along such rays changes their height by only tan(elevation) of it."""
    occlusion_probe_m: float = Field(0.03, gt=0)
    """The bottom counts as hidden when the points this far below most candidates lie behind a nearer scene
    surface in the scene view, metres."""
    occlusion_margin_m: float = Field(0.03, gt=0)
    """... nearer by more than this, metres."""
    occluded_search_xy_m: float = Field(0.15, gt=0)
    """With a hidden bottom, the support is the highest up-facing surface within this of the candidates' xy
    centre (the occluder hides the support right under them too), metres ..."""
    occluded_drop_m: float = Field(0.2, gt=0)
    """... and at most this far below their lowest point, metres."""
    rescale_keep_fraction: float = Field(0.5, gt=0, le=1)
    """Of the support heights the rescale can reach, those supporting at least this fraction of the best
    one's candidates compete, and the smallest change among them wins (a nearby box top must not beat the
    table for a few candidates more)."""
    occluder_min_kept: float = Field(0.25, gt=0, le=1)
    """A generated object too tall for the range is measured again without its points next to an occluder
    (``Clouds.gen_occluded``: the blurred depth there only lifts), while at least this fraction remains."""
    low_top_tol_m: float = Field(0.01, ge=0)
    """A generated object too low for the range stands when the real object's top, seen from above, lies
    within this of the reading (above its base) over ``low_top_min_share`` of its footprint, metres (an
    L-bracket's plate; ``check_heights``). 0: never."""
    low_top_min_share: float = Field(0.8, gt=0, le=1)
    """... that share of its footprint cells (``low_top_cell_m``)."""
    low_top_cell_m: float = Field(0.01, gt=0)
    """... in world-xy cells this wide, metres."""
    base_band_px: int = Field(6, ge=0)
    """Without a goal depth (``estimate_depth.backend: none``) the support is fitted to the scene depth in
    the goal mask's lowest rows, this many above each column's lowest mask pixel (tasks/support_from_mask.py):
    the rays there meet the support at and just behind the object's base, pixels."""
    mask_plane_dist_m: float = Field(0.01, gt=0)
    """... the level plane's inlier distance there, metres (the sensor's noise at a few metres)."""
    mask_min_inlier_share: float = Field(0.5, gt=0, le=1)
    """... the support is the lowest level holding at least this share of those points (a tray's floor behind
    its rim, not the rim), else NoSupportFound (a wall, an edge); for a goal point, the share of the points
    around it at its own height."""
    base_probe_px: tuple[int, int] = (3, 10)
    """... the rows below each base column, outside the mask, whose scene points tell whether something
    nearer hides the base (first, last, pixels below the lowest mask pixel)."""
    base_hidden_above_m: float = Field(0.02, gt=0)
    """... a base column is hidden where those points stand more than this above the support, metres."""
    max_hidden_base_share: float = Field(0.5, ge=0, le=1)
    """... more hidden base columns than this share, ..."""
    max_hidden_base_m: float = Field(0.05, ge=0)
    """... hidden by a surface that leaves the base's distance from the camera uncertain by more than this
    (its height above the support over the tangent of the view's elevation; median over the hidden columns):
    the stage fails (BaseOccluded) rather than guess. A tray's rim just in front of the base hides 3-4 cm
    of it, a box in front of the object its whole stand. Metres."""
    point_radius_px: int = Field(12, ge=1)
    """A ``goal_point``'s support: the level plane of the scene points within this of the point, pixels."""
    height_ratio_range: tuple[float, float] = (0.3, 1.6)
    """The generated object's height above the support (99th percentile of P_obj_gen) over the real
    object's (P_obj's extent along world z) must lie in this range, else GroundingInconsistent. Editors
    draw objects up to ~25% off in size; a mask on a flat recoloured patch or on half the object is
    far outside."""


class PlaceObjectConfig(Section):
    yaw: Literal["keep", "align_to_generated"] = "keep"
    """Keep the gripper's orientation (orientation consistency), or add the yaw about the support normal
    that matches the xy principal axis of P_obj_grip to that of P_obj_gen."""
    anchor: Literal["rect_centre", "centroid"] = "rect_centre"
    """Which xy point of the real object goes over the target: the centre of its minimum-area bounding
    rectangle on the support plane (robust to the one-sided view) or its point centroid."""
    refine: Literal["visible", "silhouette", "visible+silhouette", "none"] = "visible+silhouette"
    """``visible``: slide the placement until the camera-visible part of the object's box has its centroid
    on P_obj_gen's (tasks/visible_fit.py; cancels the one-sided clouds' bias towards the camera).
    ``silhouette``: fit the object's box to the goal mask in the image and move part of the way there
    (tasks/silhouette.py). ``visible+silhouette``: the first, then the second from there. ``none``: the
    footprint placement as is (the paper)."""
    silhouette_model: Literal["hull", "box"] = "hull"
    """The outline the silhouette fit projects: the convex hull of the object's cloud and its base
    (``tasks.silhouette.hull_outline``) or its bounding box (``box_outline``, the version 6 model)."""
    silhouette_weight_across: float = Field(0.9, ge=0, le=1)
    """Fraction of the silhouette fit's shift applied across the scene camera's line of sight (in the
    support plane): there the goal mask is sharp (1: the silhouette alone). 0.75 up to version 14; with
    the better outlines since (revolution, the mass pivot, the undropped hull) the fit earns more weight:
    with ``silhouette_along_huber_m`` 0.025, grounding error mean realistic seed 0 0.825 -> 0.806 cm, seed
    1 1.054 -> 1.011, hard 2.010 -> 1.833 (re-run on stored inputs; across 1.0: 0.803, 1.013, 1.833)."""
    silhouette_weight_along: float = Field(0.0, ge=0, le=1)
    """... and along it, where the silhouette knows the distance only from the object's apparent size and
    image height, confounded by the editor's size error. 0 trusts the aligned depth there; raise it
    (0.5) when the monocular depth is poor (the seed-0 ``hard`` profile measured better so)."""
    silhouette_scales: tuple[float, ...] = Field((0.8, 0.85, 0.9, 0.95, 1.0, 1.05, 1.1, 1.15, 1.2, 1.25), min_length=1)
    """Sizes of the drawn object relative to the real one the silhouette fit tries (editors draw it larger
    or smaller)."""
    silhouette_yaws_deg: tuple[float, ...] = Field(tuple(float(a) for a in range(-90, 91, 10)), min_length=1)
    """Turns of the drawn object about the support normal it tries, degrees. The editor draws the object
    turned as it likes (on the benchmark the drawn yaw differs from the held one by 85 degrees at the
    median), and the visible refit draws the box at the turn found, so the search spans +-90 degrees, all
    turns of an outline symmetric under a half turn. Grounding error against +-10 degrees: realistic seed
    0 1.147 -> 1.068 cm, held-out seed 1 1.314 -> 1.236, hard 2.163 -> 2.158; +-180 degrees (for
    asymmetric outlines) measured worse on seed 0 (1.078). A completed (round) object is fitted unturned:
    re-run on stored inputs, seed 0 0.7282 -> 0.7127 cm, seed 1 0.6873 -> 0.6827."""
    visible_model: Literal["box", "hull", "auto"] = "auto"
    """The surface the visible alignment (and its refit) draws: the object's bounding box
    (``box_surface``), the convex hull ``silhouette_model: hull`` projects (``hull_surface``), or
    ``auto``: the hull where the object is not box-like (its hull fills at most ``visible_hull_max_fill``
    of its box), else the box. An L-bracket's box is a solid block whose visible faces lie centimetres
    from the bracket's. Grounding error mean against ``box`` (the version 13 placement), re-run on stored
    inputs: realistic seed 0 0.890 -> 0.825 cm (the L-bracket 2.65 -> 1.76, the cyan bottle 0.63 -> 0.45),
    seed 1 1.062 -> 1.054, hard 2.078 -> 2.010. ``hull`` for every object: 0.841, 1.079, 2.019 (a box's
    hull, rounded by the noise at its edges, draws it worse than its box)."""
    visible_hull_max_fill: float = Field(0.8, gt=0, le=1)
    """Volume of the (uninflated) hull over that of the box above which ``auto`` takes the object for a
    box. A cylinder's is pi/4 = 0.785; on the seed-0 and seed-1 benchmarks the round objects, the cone, the
    L-bracket and the bowl measure 0.30-0.78, the boxes 0.80-0.98 (the toy car 0.65-0.82)."""
    open_margin_m: float = Field(0.015, ge=0)
    """A hollow object is drawn as its open shell (``visible_fit.open_top``: no lid, inner walls, the floor
    at the base) when the object view saw into it, more than this under its top, at half the top it saw:
    the scene camera sees a tray's floor and far inner wall, not a lid at the rim, and matching a lid to
    them put hollow objects too far along the line of sight (seed 0 and 1, along the line of sight: grey
    tray +0.68 cm mean, 7 of 7 positive; white bowl +0.46). Grounding error mean, re-run on stored inputs,
    closed -> open: realistic seed 0 0.805 -> 0.767 (the 10 trays and bowls 0.747 -> 0.436), seed 1 0.815 ->
    0.817 (3 tasks 0.500 -> 0.525), hard 1.823 -> 1.826 (8 tasks 2.261 -> 2.285). Trays, bowls and one mug
    open; the other objects are drawn as before. 0 disables, metres."""
    visible_refit: bool = True
    """``visible+silhouette``: redo the visible alignment along the line of sight with the box at the size
    and turn the silhouette fit found (False: the version 6 placement)."""
    complete: Literal["revolve+mirror", "revolve", "none"] = "revolve+mirror"
    """``revolve``: when the object cloud is that of a round object, add the unseen half of its side wall,
    as rings about the axis a shared-centre circle fit finds (tasks/complete_shape.py); every model of the
    object downstream (outlines, visible surface, anchor, the planner's object) then sees its whole width.
    ``revolve+mirror``: and when it is not round, add its mirror images about the vertical symmetry planes
    the seen parts fix (tasks/complete_mirror.py: a toy car's far side, hidden behind its cabin).
    ``none``: the observed cloud only (the version 11 placement)."""
    revolve_slice_m: float = Field(0.01, gt=0, le=0.1)
    """Height of the horizontal slices the circles are fitted to, metres."""
    revolve_max_residual: float = Field(0.1, gt=0, le=1)
    """Round means: median |point distance to its slice's circle| at most this fraction of the median
    radius (seed 0: round objects 0.007-0.074, boxes 0.13-0.23)."""
    revolve_min_span_deg: float = Field(120.0, ge=0, le=360)
    """... and the points cover at least this much of the turn about the axis."""
    revolve_min_box_over_circle: float = Field(1.0, ge=0)
    """... and the points miss the sides of their minimum-area rectangle at least this many times as much
    as their circles (a cube's corners miss a circle by less than a box's: green cubes 0.20-0.75, round
    objects 1.59 and over, on the three benchmark sets). 0 disables the test."""
    revolve_free_space_m: float = Field(0.01, gt=0)
    """A ring point is contradicted where the object view's depth sees more than this beyond it."""
    revolve_max_contradicted: float = Field(0.1, ge=0, le=1)
    """A slice's ring is left out when more than this fraction of its checked points is contradicted."""
    level: bool = True
    """Set the object down standing as the object view saw it: its up axis as held (the world's up at the
    object view, carried by the grasp) turned onto the support normal, about its centroid; the wrist
    pitches it back while it descends. The arm's start posture tilts the held object by up to 14 deg on
    the benchmark (median 3.8); set down with that tilt, a box's corner meets the support first and a tray
    wall or a shelf board above it comes closer. false: keep the gripped tilt (the version 8 placement)."""
    silhouette_along_huber_m: float = Field(0.025, ge=0, le=0.2)
    """> 0: the position along the line of sight is the Huber-robust mean of two estimates, the visible
    alignment's (after ``visible_refit``) and the silhouette fit's own: their average when they differ by
    up to twice this, else the first moved this far towards the second. The two fail apart (the aligned
    depth's scale error grows with the distance; the fit, where the base of the object is hidden or the
    mask is off), so a gross error of one moves the answer by this much at most. 0: the first alone (the
    version 7 placement). 0.015 up to version 14 (with across 0.9: 0.025 -> seed 0 0.806, seed 1 1.011, hard
    1.833; 0.035 -> 0.819, 1.009, 1.775)."""
    fit_pivot: Literal["rect_centre", "mass"] = "mass"
    """The point the silhouette fit turns the drawn object about, which is then the point of the real object
    set where the drawn one's is. The editor draws the object turned (85 degrees from the held turn at the
    seed-0 median); for an object whose mass lies off its rectangle's centre (an L-bracket: 2.3 cm) a turn
    about the rectangle's centre moves its centroid by up to 1.4 times that. ``mass``: the volume centroid of
    the hull ``silhouette_model: hull`` draws, where it lies more than ``fit_pivot_min_offset_m`` from the
    rectangle's centre (else that centre). Grounding error mean: realistic seed 0 0.973 -> 0.946 cm (the
    L-bracket 3.21 -> 2.65), seed 1 1.150 -> 1.128, hard 2.137 -> 2.097. ``rect_centre``: the version 12
    placement."""
    fit_pivot_min_offset_m: float = Field(0.012, ge=0)
    """The hull's volume centroid is biased like the cloud, towards the object camera (seed 0: up to 0.84
    cm from the rectangle's centre for boxes and round objects, 0.77-1.05 for the traffic cone, whose back
    the cloud lacks), so it is used only beyond this offset (the L-bracket: 1.55-1.73 cm)."""
    silhouette_search_m: float = Field(0.08, gt=0, le=0.3)
    """Half-width of the in-plane square searched by the silhouette fit, metres."""
    min_silhouette_iou: float = Field(0.25, ge=0, le=1)
    """The fit is used only when its best IoU reaches this (a poor goal mask says nothing reliable)."""
    self_check: Literal["refuse", "record"] = "refuse"
    """After the placement, judge whether it explains the goal mask (tasks/self_check.py): ``refuse`` raises
    ``GroundingInconsistent`` with the figures when a check is past its limit (the task exits 1 at
    ``place_object``); ``record`` only stores them (``Placement.checks``, ``confidence``). The limits below
    were set on the seed-0/1 sweeps (realistic and hard, 286 placements with a good goal image): there no
    accepted placement erred more than 6.4 cm except two whose mask the checks explain (26.8 cm, a merged
    look-alike behind a shelf's top edge, base hidden), and the refused ones were 40.4, 13.6, 3.9 and 1.8
    cm off, all on ``hard``."""
    min_outline_iou: float = Field(0.15, ge=0, le=1)
    """Refuse when the placed outline's IoU with the goal mask is below this (seed 0/1: good placements
    0.19 and up; the 13.6 cm one 0.07)."""
    max_mask_scale: float = Field(2.0, gt=1)
    """Refuse when the goal mask is more than this many times the placed object's projected size (sqrt of
    the area ratio): editors draw the object at most ~1.4 times too large (seed 0/1: good ones up to 1.84,
    a mask holding a merged neighbour 2.11)."""
    min_mask_scale: float = Field(0.55, ge=0, lt=1)
    """Refuse when the goal mask is less than this many times the placed object's projected size: it then holds
    under a third of the object's area (a lit top, a cap), and which part of the object it is stays open; the
    outline can cover it from many places (realistic seed 0: good placements 0.65 and up; a mask on half a
    marker 0.48, placed 4.2 cm off with a goal depth and 15.4 cm without). 0: never."""
    max_unexplained_part: float = Field(0.75, gt=0)
    """Refuse when a part of the goal mask the placed outline does not cover (less its rim) is larger than
    this fraction of the outline's area: a second object-like blob, or a mask that is mostly something else
    (seed 0/1: good ones 0.60 at most, 0 at the median; a recoloured box taken for the object 1.54)."""
    max_occupied_share: float = Field(0.4, gt=0, le=1)
    """Refuse when at more than this share of the goal mask's pixels on the placed object the scene depth is
    nearer than the object's front (``self_check.occupied_share``, by 3 cm + 2 % of the depth): the scene
    already holds something there (a mask on an existing object the editor recoloured; a placement pushed
    behind it). Realistic seed 0, accepted placements: depth path at most 0.02, no goal depth 0.31 (1.6 cm
    off); a recoloured box taken for the object with no goal depth 0.47 (50.7 cm off). 1: never."""
    max_base_offset_m: float = Field(0.2, gt=0)
    """Refuse when the goal mask's lowest point and the placed object's, cast onto the support plane, lie
    farther apart along the line of sight than this, metres (checked where the support is seen under the
    mask; seed 0/1: |offset| median 1.7 cm, p95 6.6 cm, max 14.8 cm: a pixel there spans up to 1 cm)."""
