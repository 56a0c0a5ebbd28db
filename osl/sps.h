// SPDX-License-Identifier: GPL-3.0-or-later
// SubPixelSurface (thesis §4.5): hash, Listing 8's height patch, Listing 6's 4-neighbour
// normal, Formula 4.3's rotation. Same float32 operations as addon/core/sps.py.

#define SPS_PRIME 289.0
#define SPS_HASH_SCALE (1.0 / 288.0)
#define SPS_DIFFUSE_SALT 101.0
#define SPS_COPY_PRIME 1019.0
#define SPS_COPY_SCALE (1.0 / 1018.0)
#define SPS_LINEAR_MIN_TWIST 1e-3  // rad per UV unit: below, straight LINEAR strokes
#define SPS_LINEAR_MIN_COS 1e-3
#define SPS_RADIAL_MIN_RADIUS 1e-12

// ((34 x + 1) x) mod 289: exact for integers x < 702
float sps_permute(float x)
{
    return mod((x * 34.0 + 1.0) * x, SPS_PRIME);
}

// x^3 mod 1019: exact for integers x < 2 * 1019
float sps_cube_round(float x)
{
    return mod(mod(x * x, SPS_COPY_PRIME) * x, SPS_COPY_PRIME);
}

// x mod 1019, twice: the second one, of a small value, is exact
float sps_reduce_copy(float x)
{
    return mod(mod(x, SPS_COPY_PRIME), SPS_COPY_PRIME);
}

// hash of the integer cell (ix, iy) with a salt; copies > 0 hash afresh with cube rounds
// keyed by the copy and the salt, independent of copy 0 and of each other
float sps_hash(float ix, float iy, float salt, float copy)
{
    if (copy > 0.0) {
        float key = sps_cube_round(sps_cube_round(sps_reduce_copy(copy)) + salt);
        float h = sps_cube_round(sps_cube_round(key + sps_reduce_copy(ix)) + sps_reduce_copy(iy));
        return h * SPS_COPY_SCALE;
    }
    float a = sps_permute(mod(ix, SPS_PRIME));
    float b = sps_permute(a + mod(iy, SPS_PRIME));
    return sps_permute(b + salt) * SPS_HASH_SCALE;
}

// Listing 8's seed multipliers, entry j * 3 + i
float sps_multiplier(int e)
{
    float c[9] = {7.21, 9.33, 11.19, 2.98, 1.0, 4.38, 3.57, 1.72, 9.61};
    return c[e];
}

// Listing 8: rows 0 and 2 in [0.5, 1], row 1 in [0, 0.5]; h[j * 3 + i]
void sps_height_patch(float sx, float sy, float salt, float copy, output float h[9])
{
    for (int e = 0; e < 9; e++) {
        float c = sps_multiplier(e);
        float r = sps_hash(floor(sx * c), floor(sy * c), mod(e + salt, SPS_PRIME), copy);
        float half_ = (e / 3 == 1) ? -0.5 : 0.5;
        h[e] = r * half_ + 0.5;
    }
}

// Listing 6 in closed form: the sum of the four cross products of normalised neighbours
vector sps_four_neighbour(float h, float hr, float hl, float ha, float hb, float strength)
{
    float dr = (hr - h) * strength, dl = (hl - h) * strength;
    float da = (ha - h) * strength, db = (hb - h) * strength;
    float ir = inversesqrt(dr * dr + 1.0), il = inversesqrt(dl * dl + 1.0);
    float ia = inversesqrt(da * da + 1.0), ib = inversesqrt(db * db + 1.0);
    float sx = ia + ib, sy = ir + il;
    return normalize(vector(sx * (dl * il - dr * ir), sy * (db * ib - da * ia), sy * sx));
}

// normal of patch point (i, j), indices wrapping
vector sps_patch_normal(float h[9], int i, int j, float strength)
{
    return sps_four_neighbour(h[j * 3 + i], h[j * 3 + (i + 1) % 3], h[j * 3 + (i + 2) % 3],
                              h[((j + 1) % 3) * 3 + i], h[((j + 2) % 3) * 3 + i], strength);
}

// Formula 4.3, then the blend from the plain normal (0, 0, 1), then to world
vector sps_finish(vector n, float c, float s, float blend, vector T, vector B, vector Nn)
{
    float rx = n[0] * c - n[1] * s, ry = n[0] * s + n[1] * c;
    vector l = normalize(vector(rx * blend, ry * blend, (n[2] - 1.0) * blend + 1.0));
    return normalize(T * l[0] + B * l[1] + Nn * l[2]);
}

// cos, sin of an angle in degrees wrapped to [0, 360)
void sps_cos_sin_deg(float degrees, output float c, output float s)
{
    float phi = mod(degrees, 360.0) * (M_PI / 180.0);
    c = cos(phi);
    s = sin(phi);
}

// the brush frame: cos φ, sin φ and (along, across) in repeat units; across is constant
// along the brush direction (a stream function), so the hashed strokes turn with the normals
void sps_brush_frame(string mode, float u, float v, float rep, float angle, float twist,
                     vector centre, vector direction,
                     output float c, output float s, output float along, output float across)
{
    if (mode == "RADIAL") {
        float du = u - centre[0], dv = v - centre[1];
        float r = sqrt(du * du + dv * dv);
        float tc = 1.0, ts = 0.0;
        if (r > 1e-12) {
            tc = -dv / r;
            ts = du / r;
        }
        float ca, sa;
        sps_cos_sin_deg(angle, ca, sa);
        c = tc * ca - ts * sa;
        s = ts * ca + tc * sa;
        // strokes on r^cos(a) e^(theta sin(a)) = const: circles, spirals, rays
        float theta = atan2(dv, du);
        along = (theta * r) * rep;
        across = exp(log(max(r, SPS_RADIAL_MIN_RADIUS)) * ca + theta * sa) * rep;
        return;
    }
    if (mode == "LINEAR") {
        // strokes solve dv/du = tan(phi(u)): v + ln|cos phi| / k = const
        sps_cos_sin_deg(angle + twist * (u - centre[0]), c, s);
        float c0, s0;
        sps_cos_sin_deg(angle, c0, s0);
        float k = twist * (M_PI / 180.0);
        along = (u * c0 + v * s0) * rep;
        if (abs(k) >= SPS_LINEAR_MIN_TWIST)
            across = (v + log(max(abs(c), SPS_LINEAR_MIN_COS)) / k) * rep;
        else
            across = (v * c0 - u * s0) * rep;
        return;
    }
    else if (mode == "INPUT") {
        float len = sqrt(direction[0] * direction[0] + direction[1] * direction[1]);
        c = 1.0;
        s = 0.0;
        if (len > 1e-12) {
            c = direction[0] / len;
            s = direction[1] / len;
        }
    }
    else if (mode == "RANDOM") {
        float phi = sps_hash(floor(u * rep), floor(v * rep), 288.0, 0.0) * M_2PI;
        c = cos(phi);
        s = sin(phi);
    }
    else {
        sps_cos_sin_deg(angle, c, s);
    }
    float pu = u * rep, pv = v * rep;
    along = pu * c + pv * s;
    across = pv * c - pu * s;
}

// Listing 11: 1 inside the sine band, else 0
float sps_sine_mask(float u, float v, float frequency, float amplitude, float width, float speed,
                    float time)
{
    float x = u + time * speed;
    float y = (v - 0.5) * 2.0;
    float base = sin(x * frequency * M_2PI) * amplitude;
    return (abs(y - base) < width / 2.0) ? 1.0 : 0.0;
}
