// SPDX-License-Identifier: GPL-3.0-or-later
// Procedural brick field (thesis §4.2, Listings 4 and 5): helpers of osl/brick.osl.
// Same arithmetic as addon/core/brick.py, the spec; random values use hashnoise, the hash of
// Blender's White Noise texture, so nodes, OSL and numpy draw the same numbers.

#ifndef BUMPKIT_BRICK_H
#define BUMPKIT_BRICK_H

#define BRICK_TINY 1e-6
#define BRICK_TINY_BEVEL 1e-9

// Listing 4: position in the cell (fx, fy in 0..1), the half-brick shift of every odd row, and
// the id row * ceil(bricks_x) + column (the piece that wrapped past u = 1 keeps its id).
void brick_cell(point uv, float bricks_x, float bricks_y,
                output float fx, output float fy, output float id)
{
    float x = uv[0] - floor(uv[0]);
    float y = uv[1] - floor(uv[1]);
    float big_x = x * bricks_x;
    float big_y = y * bricks_y;
    float row = floor(big_y);
    fy = big_y - row;
    float parity = row - floor(row * 0.5) * 2.0;
    float shifted = big_x + parity * 0.5;
    float column = floor(shifted);
    fx = shifted - column;
    float n = ceil(bricks_x);
    float col = column - n * (column > n - 0.5 ? 1.0 : 0.0);
    id = row * n + col;
}

// The mortar's share of the cell along u (mx) and v (my): Mortar in both, or with equal joints
// the u share that makes head joints as wide as bed joints in UV units (core.brick.mortar_shares).
void brick_mortar_shares(float mortar, float bricks_x, float bricks_y, float equal_joints,
                         output float mx, output float my)
{
    mx = mortar * (1.0 - equal_joints) + min(mortar * bricks_x / bricks_y, 1.0) * equal_joints;
    my = mortar;
}

// Listing 5: local UV in the brick, in the strip above the row and in the piece beside it.
void brick_local_uv(float fx, float fy, float mx, float my, float mask,
                    output float lu, output float lv)
{
    float bx = 1.0 - mx;
    float by = 1.0 - my;
    float strip = 1.0 - (fy < by ? 1.0 : 0.0);
    float brick_u = fx / max(bx, BRICK_TINY);
    float brick_v = fy / max(by, BRICK_TINY);
    float side_u = (fx - bx) / max(mx, BRICK_TINY);
    float strip_v = (fy - by) / max(my, BRICK_TINY);
    float mortar_u = side_u * (1.0 - strip) + fx * strip;
    float mortar_v = brick_v * (1.0 - strip) + strip_v * strip;
    lu = mortar_u * (1.0 - mask) + brick_u * mask;
    lv = mortar_v * (1.0 - mask) + brick_v * mask;
}

// Per-brick random values: r0 and the tilt slopes tx, ty in -1..1 from (id, seed, 0),
// the colour from (id, seed, 1), each as Blender's White Noise 3D.
void brick_random(float id, float seed, output float r0, output float tx, output float ty,
                  output color rgb)
{
    point p0 = point(id, seed, 0.0);
    point p1 = point(id, seed, 1.0);
    r0 = hashnoise(p0);
    tx = hashnoise(p0, 1.0) * 2.0 - 1.0;
    ty = hashnoise(p0, 2.0) * 2.0 - 1.0;
    rgb = color(hashnoise(p1), hashnoise(p1, 1.0), hashnoise(p1, 2.0));
}

// Smoothstep t^2 (3 - 2t) of the distance (UV units) to the nearest brick edge over the bevel.
float brick_bevel(float fx, float fy, float bx, float by, float bricks_x, float bricks_y, float bevel)
{
    float dx = min(fx, bx - fx) / bricks_x;
    float dy = min(fy, by - fy) / bricks_y;
    float t = clamp(min(dx, dy) / max(bevel, BRICK_TINY_BEVEL), 0.0, 1.0);
    return t * t * (3.0 - t * 2.0);
}

#endif
