//! Whether each species' contact-history slots (`max_contacts`, or the scene's
//! `max_contacts_per_particle`) are enough for the scene's size range. A large sphere among
//! small ones can touch many of them: up to the kissing bound, the number of spherical caps of
//! half-angle asin(r / (R + r)) that fit on a sphere, 2 / (1 - cos). Random packings reach about
//! half of that (monodisperse: some 6 of the 12 a sphere can touch), so a species whose slots are
//! below half the bound against the smallest species gets a warning before it runs, rather than
//! a slot overflow hours into a formation. Slots are per species, so the few large spheres of a
//! wide size range can have many without the many small ones paying for them.

use super::Scene;

/// The most spheres of radius `r` that can touch one of radius `big` (the caps bound).
pub fn kissing_bound(big: f64, r: f64) -> f64 {
    let sin = r / (big + r);
    2.0 / (1.0 - (1.0 - sin * sin).sqrt())
}

/// Most slots a particle may have (a range of 1:10 needs about 240 for its largest spheres).
pub const MAX_SLOTS: u32 = 256;

/// The slots a species of radius `big` needs in a packed pile with spheres of radius `small`.
pub fn packed_contacts(big: f64, small: f64) -> f64 {
    0.5 * kissing_bound(big, small)
}

/// A warning for each species of free particles that could have more contacts with the
/// smallest species than its slots hold in a packed pile; none where the slots suffice or
/// there are no contacts.
pub fn slot_warnings(scene: &Scene) -> Vec<String> {
    if scene.material.is_none() {
        return Vec::new();
    }
    // The radii of free particles: a fixed sphere is a wall or a floor, not part of a packing.
    let p = &scene.particles;
    let mut free = vec![false; scene.species.len()];
    for (&k, &fixed) in p.species.iter().zip(&p.fixed) {
        free[k as usize] |= !fixed;
    }
    let small = (scene.species.iter().zip(&free))
        .filter(|(_, &f)| f)
        .map(|(s, _)| s.radius)
        .fold(f64::INFINITY, f64::min);
    if !(small > 0.0 && small.is_finite()) {
        return Vec::new();
    }
    let mut out = Vec::new();
    for (i, (s, _)) in scene
        .species
        .iter()
        .zip(&free)
        .enumerate()
        .filter(|(_, (_, &f))| f)
    {
        let bound = kissing_bound(s.radius, small);
        let packed = packed_contacts(s.radius, small);
        if packed <= s.slots as f64 {
            continue;
        }
        let fix = if packed <= MAX_SLOTS as f64 {
            format!(
                "give species[{i}] \"max_contacts\": {:.0} (slots are per species: the others keep theirs)",
                packed.ceil()
            )
        } else {
            format!(
                "even the largest allowed, {MAX_SLOTS}, may not hold them: narrow the size range (the largest allowed ratio for {MAX_SLOTS} slots is about {:.1})",
                largest_ratio(MAX_SLOTS)
            )
        };
        out.push(format!(
            "species \"{}\": a {} m sphere can touch up to {bound:.0} spheres of {small} m, and in a packed pile about half as many ({packed:.0}), more than its {} contact slots: a formation or a settle may stop with a slot overflow; {fix}",
            s.name, s.radius, s.slots
        ));
    }
    out
}

/// The largest size ratio R / r whose packed contacts (half the kissing bound) fit in `slots`:
/// 2 / (1 - cos) = 2 slots gives cos = 1 - 1 / slots, and sin = r / (R + r).
fn largest_ratio(slots: u32) -> f64 {
    let cos = 1.0 - 1.0 / slots as f64;
    1.0 / (1.0 - cos * cos).sqrt() - 1.0
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn kissing_bound_of_equal_spheres_is_the_caps_bound() {
        // Equal spheres: caps of 30 degrees, 2 / (1 - cos 30) = 14.9 (the true kissing number
        // is 12; the caps bound is an upper bound).
        let b = kissing_bound(1.0, 1.0);
        assert!(
            (b - 2.0 / (1.0 - 0.75f64.sqrt())).abs() < 1e-12 && b > 12.0,
            "{b}"
        );
        // A large sphere holds more of the small ones: 1:2 about 35, 1:4 about 99.
        assert!((kissing_bound(2.0, 1.0) - 34.97).abs() < 0.01);
        assert!((kissing_bound(4.0, 1.0) - 98.99).abs() < 0.01);
    }

    #[test]
    fn the_largest_ratio_for_64_slots_is_between_4_and_5_and_for_the_most_beyond_10() {
        let r = largest_ratio(64);
        assert!(r > 4.0 && r < 5.0, "{r}");
        assert!(packed_contacts(r, 1.0) <= 64.0 + 1e-6);
        assert!(largest_ratio(MAX_SLOTS) > 10.0 && packed_contacts(10.0, 1.0) < MAX_SLOTS as f64);
    }
}
