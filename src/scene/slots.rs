//! Whether a scene's contact-history slots (`max_contacts_per_particle`) are enough for its size
//! range. A large sphere among small ones can touch many of them: up to the kissing bound, the
//! number of spherical caps of half-angle asin(r / (R + r)) that fit on a sphere, 2 / (1 - cos).
//! Random packings reach about half of that (monodisperse: some 6 of the 12 a sphere can touch),
//! so a scene whose slots are below half the bound for its largest and smallest species gets a
//! warning before it runs, rather than a slot overflow hours into a formation.

use super::Scene;

/// The most spheres of radius `r` that can touch one of radius `big` (the caps bound).
pub fn kissing_bound(big: f64, r: f64) -> f64 {
    let sin = r / (big + r);
    2.0 / (1.0 - (1.0 - sin * sin).sqrt())
}

/// Most slots a scene may have: the GPU gather holds at most this many partners a particle.
pub const MAX_SLOTS: u32 = 64;

/// A warning where the largest species of free particles could have more contacts with the
/// smallest than the scene's slots hold in a packed pile; None where the slots suffice or there
/// are no contacts.
pub fn slot_warning(scene: &Scene) -> Option<String> {
    scene.material?;
    // The radii of free particles: a fixed sphere is a wall or a floor, not part of a packing.
    let p = &scene.particles;
    let mut free = vec![false; scene.species.len()];
    for (&k, &fixed) in p.species.iter().zip(&p.fixed) {
        free[k as usize] |= !fixed;
    }
    let radii = scene
        .species
        .iter()
        .zip(&free)
        .filter(|(_, &f)| f)
        .map(|(s, _)| s.radius);
    let (small, big) = radii.fold((f64::INFINITY, 0.0f64), |(a, b), r| (a.min(r), b.max(r)));
    if !(small > 0.0 && small.is_finite()) {
        return None;
    }
    let bound = kissing_bound(big, small);
    let packed = 0.5 * bound;
    if packed <= scene.max_slots as f64 {
        return None;
    }
    let fix = if packed <= MAX_SLOTS as f64 {
        format!(
            "raise max_contacts_per_particle to about {:.0}",
            packed.ceil()
        )
    } else {
        format!(
            "even the largest allowed, {MAX_SLOTS}, may not hold them: narrow the size range (the largest allowed ratio for {MAX_SLOTS} slots is about {:.1})",
            largest_ratio(MAX_SLOTS)
        )
    };
    Some(format!(
        "a {big} m sphere can touch up to {bound:.0} spheres of {small} m, and a packed pile about half as many ({packed:.0}), more than max_contacts_per_particle = {}: a formation or a settle may stop with a slot overflow; {fix}",
        scene.max_slots
    ))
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
    fn the_largest_ratio_for_64_slots_is_between_4_and_5() {
        let r = largest_ratio(64);
        assert!(r > 4.0 && r < 5.0, "{r}");
        assert!(0.5 * kissing_bound(r, 1.0) <= 64.0 + 1e-6);
    }
}
