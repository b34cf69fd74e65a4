// junctions.wgsl — a sphere's contacts with the base (MODEL §2, §7): the
// geometric contacts of common.wgsl, or with adhesion (ADHESION) junctions
// that hold in tension and compression until stretched beyond
// δ_b(τ) = δ_b0 (1 + β ln(1 + τ/τ_c)), τ their age. Included after the
// stage's bindings (step_bindings.wgsl or ensemble_bindings.wgsl), which
// declare:
//
//   jslots  storage rw  vec2<i32> per slot: (base index or −1, step formed),
//                       SLOTS per sphere of the contact rows, this
//                       system's from P.slot_start
//   jstats  storage rw  atomic<u32>, per system from P.stats_start:
//                       [formed, broken, overflow, sphere, step, –, –, –,
//                       32 lifetime bins]
//
// Mirrors base_contacts / junction_contacts in src/cpu/step.rs and the
// contact choice of CpuStepper (src/cpu/mod.rs: contacts).

// Junction slots per sphere (adhesion.slots).
override SLOTS: u32 = 4u;

// The lifetime bin of a junction `age` steps old: ⌊log2 max(age, 1)⌋.
fn lifetime_bin(age: u32) -> u32 {
    return u32(firstLeadingBit(max(age, 1u)));
}

// Sphere `sphere`'s junctions at slots slot0 … slot0 + SLOTS − 1, at (x, y)
// and global step `step`: first each junction, a spring k_sb that breaks
// beyond δ_b(τ) (its energy then booked as lost); then every candidate
// within l0 not yet a junction becomes one in the first free slot. The
// slots are read once: bit masks keep which are free and which candidates
// (⌊x⌋ − 1 + m, m < 4) are held, the same choices as the CPU's searches.
fn junction_contacts(slot0: u32, sphere: u32, x: f32, y: f32, step: u32, sample: bool) -> Contacts {
    var ct = no_contacts();
    let st = P.stats_start;
    let j0 = i32(floor(x)) - 1;
    let c0 = j0 + P.base_origin;
    var free = 0u;
    var held = 0u;
    for (var s = 0u; s < SLOTS; s++) {
        let j = jslots[slot0 + s];
        if (j.x < 0) {
            free = free | (1u << s);
            continue;
        }
        let j_rel = j.x - P.base_origin;
        let d = base_offset(j_rel, j.x, x, y);
        let sp = spring_force(d.x, d.y, P.k_sb, 1.0);
        let age = step - u32(j.y);
        var limit = P.break_length;
        if (P.beta > 0.0) {
            let tau = f32(age) * P.dt;
            limit = P.break_length * (1.0 + P.beta * ln1p_twin(tau * P.inv_tau_c));
        }
        if (sp.ext > limit) {
            jslots[slot0 + s] = vec2<i32>(-1, 0);
            free = free | (1u << s);
            atomicAdd(&jstats[st + 1u], 1u);
            atomicAdd(&jstats[st + 8u + lifetime_bin(age)], 1u);
            ct.lost = ct.lost + 0.5 * P.k_sb * sp.ext * sp.ext;
        } else {
            // A junction in tension does not age (MODEL §7).
            if (P.age_in_tension == 0u && sp.ext > 0.0) {
                jslots[slot0 + s] = vec2<i32>(j.x, bitcast<i32>(bitcast<u32>(j.y) + 1u));
            }
            ct = add_contact(ct, sp.f, sp.ext, sample);
            let d = j.x - c0;
            if (d >= 0 && d < 4) {
                held = held | (1u << u32(d));
            }
        }
    }
    for (var m = 0; m < 4; m++) {
        let j_rel = j0 + m;
        let bi = j_rel + P.base_origin;
        if (((held >> u32(m)) & 1u) != 0u || bi < i32(P.base_start) || bi >= i32(P.base_start + P.base_len)) {
            continue;
        }
        let d = base_offset(j_rel, bi, x, y);
        let c = contact_force(d.x, d.y, P.k_sb);
        if (c.on) {
            ct = add_contact(ct, c.f, c.ext, sample);
            if (free != 0u) {
                jslots[slot0 + firstTrailingBit(free)] = vec2<i32>(bi, i32(step));
                free = free & (free - 1u);
                atomicAdd(&jstats[st], 1u);
            } else if (atomicExchange(&jstats[st + 2u], 1u) == 0u) {
                atomicStore(&jstats[st + 3u], sphere);
                atomicStore(&jstats[st + 4u], step);
            }
        }
    }
    return ct;
}

// The base's terms on sphere (col, row) at state `me` and global step
// `step`: none above the contact rows (or where the pipeline leaves the
// contacts out, `contacts` a constant), junctions with adhesion, else the
// geometric contacts.
fn sphere_contacts(col: u32, row: u32, me: vec4<f32>, step: u32, sample: bool, contacts: bool) -> Contacts {
    if (!(contacts && (row == 0u || P.all_rows != 0u))) {
        return no_contacts();
    }
    let x = f32(col) + me.x;
    if (ADHESION) {
        let i = row * P.nx + col;
        var sphere = col;
        if (P.all_rows != 0u) {
            sphere = i;
        }
        return junction_contacts(P.slot_start + sphere * SLOTS, i, x, me.y, step, sample);
    }
    return base_contacts(x, me.y, sample);
}
