//! A root's bracket narrowed by regula falsi with the Illinois rule, for the
//! race's event searches: on the step length, each try a model step
//! (`stepping::Racing::locate`), and on a step's continuous extension, each
//! try a cubic (`race::Stages::crossing`).
//!
//! From [a, b] with g(a), g(b) of opposite signs, the next try is the
//! secant's root a − g(a)·(b − a)/(g(b) − g(a)); the try replaces the end
//! whose value has its sign, and when the same end is replaced twice
//! running the other end's value is halved, so that neither end sticks
//! (Dowell & Jarratt 1971). Superlinear, never leaves the bracket.

/// The bracket and the memory of which end was replaced last.
#[derive(Debug, Clone, Copy)]
pub(super) struct Illinois {
    a: f64,
    ga: f64,
    b: f64,
    gb: f64,
    replaced_a: Option<bool>,
}

impl Illinois {
    /// The bracket [a, b] with its values g(a) and g(b).
    pub(super) fn new(a: f64, ga: f64, b: f64, gb: f64) -> Illinois {
        Illinois {
            a,
            ga,
            b,
            gb,
            replaced_a: None,
        }
    }

    /// Whether the ends' values differ (else no secant can be drawn).
    pub(super) fn open(&self) -> bool {
        self.gb != self.ga
    }

    /// Take g(x) = `g` at the try `x` into the bracket; the next try.
    pub(super) fn next(&mut self, x: f64, g: f64) -> f64 {
        let side_a = (g < 0.0) == (self.ga < 0.0);
        if side_a {
            (self.a, self.ga) = (x, g);
            if self.replaced_a == Some(true) {
                self.gb *= 0.5;
            }
        } else {
            (self.b, self.gb) = (x, g);
            if self.replaced_a == Some(false) {
                self.ga *= 0.5;
            }
        }
        self.replaced_a = Some(side_a);
        self.a - self.ga * (self.b - self.a) / (self.gb - self.ga)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// √2 as the root of x² − 2 on [0, 2]: to 1e-12 within a dozen tries,
    /// each inside the bracket.
    #[test]
    fn the_root_of_x_squared_less_two_by_hand() {
        let g = |x: f64| x * x - 2.0;
        let mut bracket = Illinois::new(0.0, g(0.0), 2.0, g(2.0));
        let mut x = 1.0;
        let mut tries = 0;
        while (g(x)).abs() > 1e-12 {
            x = bracket.next(x, g(x));
            assert!((0.0..=2.0).contains(&x), "{x} left the bracket");
            tries += 1;
            assert!(tries <= 12, "{tries} tries, at {x}");
        }
        assert!((x - 2f64.sqrt()).abs() < 1e-12);
        assert!(bracket.open());
    }
}
