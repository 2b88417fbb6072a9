"""The shelf of a vpush scene JSON as boxes, shared by the PyBullet cross-check scripts."""


def shelf_boxes(shelf):
    """The shelf's static boxes as (centre, half extents): board, back wall, side walls, board above."""
    x0, x1 = shelf["interior_x_m"]
    y0, y1 = shelf["interior_y_m"]
    t, b = shelf["wall_thickness_m"], shelf["board_thickness_m"]
    top = shelf["board_top_z_m"]
    ceiling = top + shelf["clear_height_m"]
    z_bottom, z_top = top - b, ceiling + b
    boxes = [
        ((x0 - t, y0, z_bottom), (x1 + t, y1 + t, top)),
        ((x0 - t, y1, z_bottom), (x1 + t, y1 + t, z_top)),
        ((x0 - t, y0, z_bottom), (x0, y1 + t, z_top)),
        ((x1, y0, z_bottom), (x1 + t, y1 + t, z_top)),
        ((x0 - t, y0, ceiling), (x1 + t, y1 + t, z_top)),
    ]
    return [
        ([(lo[i] + hi[i]) / 2 for i in range(3)], [(hi[i] - lo[i]) / 2 for i in range(3)])
        for lo, hi in boxes
    ]
