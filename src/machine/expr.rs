//! Linear expressions of a link field: `"Y + L2"`, `"theta4 + A"`, `"-L4"`, `"90"`,
//! `"2*L1 - (L3 + 0.5)"`.
//!
//! The Jacobian of the chain is the derivative of each link matrix times the
//! coefficients of its fields, so a field must stay affine in the symbols. The parser
//! therefore evaluates the expression into `constant + sum(coef * symbol)` and refuses
//! anything that would make it non-linear (a product of two symbols, a division by a
//! symbol, a function call).

use std::collections::BTreeMap;

/// An affine combination of named symbols, as parsed (symbols not yet resolved).
#[derive(Debug, Clone, PartialEq)]
pub struct Affine {
    pub constant: f64,
    /// Symbol name -> coefficient, in a stable order. Zero coefficients are dropped.
    pub terms: BTreeMap<String, f64>,
}

impl Affine {
    fn constant(c: f64) -> Self {
        Affine { constant: c, terms: BTreeMap::new() }
    }

    fn symbol(name: &str) -> Self {
        let mut terms = BTreeMap::new();
        terms.insert(name.to_string(), 1.0);
        Affine { constant: 0.0, terms }
    }

    fn is_constant(&self) -> bool {
        self.terms.is_empty()
    }

    fn add(mut self, other: Affine, sign: f64) -> Affine {
        self.constant += sign * other.constant;
        for (k, v) in other.terms {
            *self.terms.entry(k).or_insert(0.0) += sign * v;
        }
        self.terms.retain(|_, v| *v != 0.0);
        self
    }

    fn scale(mut self, s: f64) -> Affine {
        self.constant *= s;
        for v in self.terms.values_mut() {
            *v *= s;
        }
        self.terms.retain(|_, v| *v != 0.0);
        self
    }
}

#[derive(Debug, Clone, PartialEq)]
enum Token {
    Num(f64),
    Ident(String),
    Op(char),
}

fn tokenize(src: &str) -> Result<Vec<Token>, String> {
    let chars: Vec<char> = src.chars().collect();
    let mut out = Vec::new();
    let mut i = 0;
    while i < chars.len() {
        let c = chars[i];
        if c.is_whitespace() {
            i += 1;
        } else if c.is_ascii_digit() || c == '.' {
            let start = i;
            while i < chars.len() && (chars[i].is_ascii_digit() || chars[i] == '.') {
                i += 1;
            }
            // exponent: 1e-3, 2.5E+2
            if i < chars.len() && (chars[i] == 'e' || chars[i] == 'E') {
                let mut j = i + 1;
                if j < chars.len() && (chars[j] == '+' || chars[j] == '-') {
                    j += 1;
                }
                if j < chars.len() && chars[j].is_ascii_digit() {
                    i = j;
                    while i < chars.len() && chars[i].is_ascii_digit() {
                        i += 1;
                    }
                }
            }
            let text: String = chars[start..i].iter().collect();
            let v: f64 = text.parse().map_err(|_| format!("`{text}` is not a number"))?;
            out.push(Token::Num(v));
        } else if c.is_alphabetic() || c == '_' {
            let start = i;
            while i < chars.len() && (chars[i].is_alphanumeric() || chars[i] == '_') {
                i += 1;
            }
            out.push(Token::Ident(chars[start..i].iter().collect()));
        } else if "+-*/()".contains(c) {
            out.push(Token::Op(c));
            i += 1;
        } else {
            return Err(format!("unexpected character `{c}`"));
        }
    }
    Ok(out)
}

/// Deepest nesting of parentheses and signs a field may have. The parser recurses
/// once per level: without a limit a hostile or broken file overflows the stack.
pub const MAX_DEPTH: usize = 64;

struct Parser {
    tokens: Vec<Token>,
    pos: usize,
    depth: usize,
}

impl Parser {
    fn peek(&self) -> Option<&Token> {
        self.tokens.get(self.pos)
    }

    fn next(&mut self) -> Option<Token> {
        let t = self.tokens.get(self.pos).cloned();
        self.pos += 1;
        t
    }

    // expr := term (('+'|'-') term)*
    fn expr(&mut self) -> Result<Affine, String> {
        let mut acc = self.term()?;
        while let Some(Token::Op(op @ ('+' | '-'))) = self.peek().cloned() {
            self.pos += 1;
            let rhs = self.term()?;
            acc = acc.add(rhs, if op == '+' { 1.0 } else { -1.0 });
        }
        Ok(acc)
    }

    // term := unary (('*'|'/') unary)*
    fn term(&mut self) -> Result<Affine, String> {
        let mut acc = self.unary()?;
        while let Some(Token::Op(op @ ('*' | '/'))) = self.peek().cloned() {
            self.pos += 1;
            let rhs = self.unary()?;
            acc = if op == '*' {
                if rhs.is_constant() {
                    acc.scale(rhs.constant)
                } else if acc.is_constant() {
                    rhs.scale(acc.constant)
                } else {
                    return Err("non-linear expression: a product of two symbols \
                                (a field must be a linear combination of parameters and joints)"
                        .into());
                }
            } else {
                if !rhs.is_constant() {
                    return Err("non-linear expression: division by a symbol \
                                (a field must be a linear combination of parameters and joints)"
                        .into());
                }
                if rhs.constant == 0.0 {
                    return Err("division by zero".into());
                }
                acc.scale(1.0 / rhs.constant)
            };
        }
        Ok(acc)
    }

    fn enter(&mut self) -> Result<(), String> {
        self.depth += 1;
        if self.depth > MAX_DEPTH {
            return Err(format!("nested more than {MAX_DEPTH} levels deep (parentheses and signs): simplify it"));
        }
        Ok(())
    }

    // unary := ('+'|'-') unary | atom
    fn unary(&mut self) -> Result<Affine, String> {
        self.enter()?;
        let out = self.unary_inner();
        self.depth -= 1;
        out
    }

    fn unary_inner(&mut self) -> Result<Affine, String> {
        match self.peek() {
            Some(Token::Op('-')) => {
                self.pos += 1;
                Ok(self.unary()?.scale(-1.0))
            }
            Some(Token::Op('+')) => {
                self.pos += 1;
                self.unary()
            }
            _ => self.atom(),
        }
    }

    // atom := number | identifier | '(' expr ')'
    fn atom(&mut self) -> Result<Affine, String> {
        match self.next() {
            Some(Token::Num(v)) => Ok(Affine::constant(v)),
            Some(Token::Ident(name)) => {
                if let Some(Token::Op('(')) = self.peek() {
                    return Err(format!(
                        "non-linear expression: function `{name}(...)` \
                         (a field must be a linear combination of parameters and joints)"
                    ));
                }
                Ok(Affine::symbol(&name))
            }
            Some(Token::Op('(')) => {
                let inner = self.expr()?;
                match self.next() {
                    Some(Token::Op(')')) => Ok(inner),
                    _ => Err("missing `)`".into()),
                }
            }
            Some(Token::Op(c)) => Err(format!("unexpected `{c}`")),
            None => Err("expression ends too early".into()),
        }
    }
}

/// Parse a field expression into an affine combination of symbols.
pub fn parse(src: &str) -> Result<Affine, String> {
    if src.trim().is_empty() {
        return Err("empty expression".into());
    }
    let tokens = tokenize(src)?;
    let mut p = Parser { tokens, pos: 0, depth: 0 };
    let out = p.expr()?;
    if p.pos < p.tokens.len() {
        return Err(format!("unexpected `{}` after the expression", describe(&p.tokens[p.pos])));
    }
    if !out.constant.is_finite() || out.terms.values().any(|v| !v.is_finite()) {
        return Err("expression is not finite".into());
    }
    Ok(out)
}

fn describe(t: &Token) -> String {
    match t {
        Token::Num(v) => v.to_string(),
        Token::Ident(s) => s.clone(),
        Token::Op(c) => c.to_string(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn terms(a: &Affine) -> Vec<(&str, f64)> {
        a.terms.iter().map(|(k, v)| (k.as_str(), *v)).collect()
    }

    #[test]
    fn parses_the_paper_fields() {
        let e = parse("Z - L1 + L4").unwrap();
        assert_eq!(e.constant, 0.0);
        assert_eq!(terms(&e), vec![("L1", -1.0), ("L4", 1.0), ("Z", 1.0)]);
        let e = parse("theta4 + A").unwrap();
        assert_eq!(terms(&e), vec![("A", 1.0), ("theta4", 1.0)]);
        let e = parse("-L4").unwrap();
        assert_eq!(terms(&e), vec![("L4", -1.0)]);
        let e = parse("90").unwrap();
        assert_eq!(e.constant, 90.0);
        assert!(e.terms.is_empty());
    }

    #[test]
    fn folds_constants_and_parentheses() {
        let e = parse("2*(L1 - 0.5) + L1/4 - 1e1").unwrap();
        assert!((e.constant - (-11.0)).abs() < 1e-15);
        assert_eq!(terms(&e), vec![("L1", 2.25)]);
        // a symbol cancelling out disappears
        let e = parse("L1 - L1 + 3").unwrap();
        assert!(e.terms.is_empty());
        assert_eq!(e.constant, 3.0);
    }

    #[test]
    fn refuses_non_linear_and_malformed() {
        for bad in ["L1*L2", "Y/L2", "sin(A)", "A +", "(A", "", "A $ B", "1..2", "3 A"] {
            assert!(parse(bad).is_err(), "{bad} should be refused");
        }
        assert!(parse("L1*L2").unwrap_err().contains("non-linear"));
        assert!(parse("cos(A)").unwrap_err().contains("non-linear"));
    }

    #[test]
    fn deep_nesting_is_refused_not_a_stack_overflow() {
        let deep = format!("{}L1{}", "(".repeat(100_000), ")".repeat(100_000));
        assert!(parse(&deep).unwrap_err().contains("nested more than 64"));
        let signs = format!("{}L1", "-".repeat(100_000));
        assert!(parse(&signs).unwrap_err().contains("nested more than"));
        let ok = format!("{}L1{}", "(".repeat(20), ")".repeat(20));
        assert_eq!(parse(&ok).unwrap().terms.len(), 1);
    }
}
