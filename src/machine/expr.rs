//! Expressions of a link field: `"Y + L2"`, `"theta4 + A"`, `"-L4"`, `"90"`,
//! `"2*L1 - (L3 + 0.5)"`, and smooth functions of the joints such as
//! `"theta2 + q2 + c2 * cos(q2) + c23 * cos(q2 + q3)"` (joint compliance under gravity).
//!
//! The Jacobian of the chain is the derivative of each link matrix times the
//! derivative of its fields by the parameters, so a field must stay linear in the
//! parameters: `constant(q) + sum(coef_k(q) * p_k)`, each coefficient any function of
//! the joints. The parser evaluates the expression into that form and refuses anything
//! non-linear in a parameter (a product of two parameters, a division by one, a
//! function of one). Trigonometric functions take their argument in degrees, the unit
//! of revolute joints and angle fields.

use std::collections::BTreeMap;
use std::sync::Arc;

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

/// Most tokens (numbers, symbols, operators, parentheses) a field may have. A real
/// field has a few dozen; the cap bounds the depth of the function tree that the
/// evaluation recurses through, and with the tree's nodes shared (never copied) the
/// parse does a bounded amount of work per token.
pub const MAX_TOKENS: usize = 512;

struct Parser<'r> {
    tokens: Vec<Token>,
    pos: usize,
    depth: usize,
    /// The joint index of a symbol, None for a parameter.
    joint: &'r dyn Fn(&str) -> Option<usize>,
}

impl Parser<'_> {
    fn peek(&self) -> Option<&Token> {
        self.tokens.get(self.pos)
    }

    fn next(&mut self) -> Option<Token> {
        let t = self.tokens.get(self.pos).cloned();
        self.pos += 1;
        t
    }

    // expr := term (('+'|'-') term)*
    fn expr(&mut self) -> Result<Lin, String> {
        let mut acc = self.term()?;
        while let Some(Token::Op(op @ ('+' | '-'))) = self.peek().cloned() {
            self.pos += 1;
            let rhs = self.term()?;
            acc = acc.add(rhs, if op == '+' { 1.0 } else { -1.0 });
        }
        Ok(acc)
    }

    // term := unary (('*'|'/') unary)*
    fn term(&mut self) -> Result<Lin, String> {
        let mut acc = self.unary()?;
        while let Some(Token::Op(op @ ('*' | '/'))) = self.peek().cloned() {
            self.pos += 1;
            let rhs = self.unary()?;
            acc = if op == '*' { acc.mul(rhs)? } else { acc.div(rhs)? };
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
    fn unary(&mut self) -> Result<Lin, String> {
        self.enter()?;
        let out = self.unary_inner();
        self.depth -= 1;
        out
    }

    fn unary_inner(&mut self) -> Result<Lin, String> {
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

    // atom := number | identifier | function '(' expr ')' | '(' expr ')'
    fn atom(&mut self) -> Result<Lin, String> {
        match self.next() {
            Some(Token::Num(v)) => Ok(Lin::constant(v)),
            Some(Token::Ident(name)) => {
                if let Some(Token::Op('(')) = self.peek() {
                    let f = Func::parse(&name)?;
                    self.pos += 1;
                    self.enter()?;
                    let arg = self.expr();
                    self.depth -= 1;
                    let arg = arg?;
                    return match self.next() {
                        Some(Token::Op(')')) => arg.call(f, &name),
                        _ => Err(format!("missing `)` after the argument of `{name}`")),
                    };
                }
                Ok(match (self.joint)(&name) {
                    Some(j) => Lin::joint(&name, j),
                    None => Lin::symbol(&name),
                })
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

/// A smooth function a field may apply to the joints.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Func {
    Sin,
    Cos,
    Tan,
    Exp,
    Sqrt,
}

impl Func {
    fn parse(name: &str) -> Result<Func, String> {
        Ok(match name {
            "sin" => Func::Sin,
            "cos" => Func::Cos,
            "tan" => Func::Tan,
            "exp" => Func::Exp,
            "sqrt" => Func::Sqrt,
            _ => return Err(format!("unknown function `{name}(...)`: use sin, cos, tan (of degrees), exp or sqrt")),
        })
    }

    fn apply(self, x: f64) -> f64 {
        const DEG: f64 = std::f64::consts::PI / 180.0;
        match self {
            Func::Sin => (x * DEG).sin(),
            Func::Cos => (x * DEG).cos(),
            Func::Tan => (x * DEG).tan(),
            Func::Exp => x.exp(),
            Func::Sqrt => x.sqrt(),
        }
    }
}

/// A function of the joint values (chain order, mm and deg).
#[derive(Debug, Clone, PartialEq)]
pub enum Node {
    Num(f64),
    Joint(usize),
    Add(Arc<Node>, Arc<Node>),
    Mul(Arc<Node>, Arc<Node>),
    Div(Arc<Node>, Arc<Node>),
    Call(Func, Arc<Node>),
}

impl Node {
    pub fn eval(&self, q: &[f64]) -> f64 {
        match self {
            Node::Num(v) => *v,
            Node::Joint(j) => q.get(*j).copied().unwrap_or(f64::NAN),
            Node::Add(a, b) => a.eval(q) + b.eval(q),
            Node::Mul(a, b) => a.eval(q) * b.eval(q),
            Node::Div(a, b) => a.eval(q) / b.eval(q),
            Node::Call(f, a) => f.apply(a.eval(q)),
        }
    }

    /// The joints the function reads.
    pub fn joints(&self, out: &mut Vec<usize>) {
        match self {
            Node::Num(_) => {}
            Node::Joint(j) => out.push(*j),
            Node::Add(a, b) | Node::Mul(a, b) | Node::Div(a, b) => {
                a.joints(out);
                b.joints(out);
            }
            Node::Call(_, a) => a.joints(out),
        }
    }

    fn times(self, c: f64) -> Node {
        if c == 1.0 { self } else { Node::Mul(Arc::new(Node::Num(c)), Arc::new(self)) }
    }
}

/// A field as parsed: the affine part (constant coefficients of parameters and
/// joints) and the smooth terms `coef(q) * parameter` (or `f(q)` alone, `None`).
#[derive(Debug, Clone, PartialEq)]
pub struct Lin {
    pub affine: Affine,
    pub smooth: Vec<(Option<String>, Node)>,
    /// Joint symbols of the affine part, by name: their index.
    joints: BTreeMap<String, usize>,
}

impl Lin {
    fn constant(c: f64) -> Lin {
        Lin { affine: Affine::constant(c), smooth: Vec::new(), joints: BTreeMap::new() }
    }

    fn symbol(name: &str) -> Lin {
        Lin { affine: Affine::symbol(name), smooth: Vec::new(), joints: BTreeMap::new() }
    }

    fn joint(name: &str, j: usize) -> Lin {
        let mut l = Lin::symbol(name);
        l.joints.insert(name.to_string(), j);
        l
    }

    fn is_constant(&self) -> bool {
        self.affine.is_constant() && self.smooth.is_empty()
    }

    fn has_params(&self) -> bool {
        self.affine.terms.keys().any(|k| !self.joints.contains_key(k)) || self.smooth.iter().any(|(p, _)| p.is_some())
    }

    /// The whole expression as a function of the joints (it has no parameter).
    fn node(&self) -> Node {
        let mut n = Node::Num(self.affine.constant);
        for (k, c) in &self.affine.terms {
            let j = Node::Joint(self.joints.get(k).copied().unwrap_or(usize::MAX)).times(*c);
            n = Node::Add(Arc::new(n), Arc::new(j));
        }
        for (_, m) in &self.smooth {
            n = Node::Add(Arc::new(n), Arc::new(m.clone()));
        }
        n
    }

    fn add(mut self, other: Lin, sign: f64) -> Lin {
        self.affine = self.affine.add(other.affine, sign);
        self.joints.extend(other.joints);
        self.smooth.extend(other.smooth.into_iter().map(|(p, n)| (p, n.times(sign))));
        self
    }

    fn scale(mut self, c: f64) -> Lin {
        self.affine = self.affine.scale(c);
        self.smooth = self.smooth.into_iter().map(|(p, n)| (p, n.times(c))).collect();
        self
    }

    /// Every term of `self` times the joint function `n` (or divided by it).
    fn times_node(self, n: &Node, divide: bool) -> Lin {
        let op = |m: Node| {
            if divide {
                Node::Div(Arc::new(m), Arc::new(n.clone()))
            } else {
                Node::Mul(Arc::new(m), Arc::new(n.clone()))
            }
        };
        let mut smooth = Vec::new();
        if self.affine.constant != 0.0 {
            smooth.push((None, op(Node::Num(self.affine.constant))));
        }
        for (k, c) in &self.affine.terms {
            match self.joints.get(k) {
                Some(&j) => smooth.push((None, op(Node::Joint(j).times(*c)))),
                None => smooth.push((Some(k.clone()), op(Node::Num(*c)))),
            }
        }
        smooth.extend(self.smooth.into_iter().map(|(p, m)| (p, op(m))));
        Lin { affine: Affine::constant(0.0), smooth, joints: BTreeMap::new() }
    }

    fn mul(self, rhs: Lin) -> Result<Lin, String> {
        if rhs.is_constant() {
            let c = rhs.affine.constant;
            return Ok(self.scale(c));
        }
        if self.is_constant() {
            let c = self.affine.constant;
            return Ok(rhs.scale(c));
        }
        if !self.has_params() {
            return Ok(rhs.times_node(&self.node(), false));
        }
        if !rhs.has_params() {
            return Ok(self.times_node(&rhs.node(), false));
        }
        Err("non-linear expression: a product of two parameters \
             (a field must be linear in the parameters; functions of the joints are fine)"
            .into())
    }

    fn div(self, rhs: Lin) -> Result<Lin, String> {
        if rhs.has_params() {
            return Err("non-linear expression: division by a parameter \
                        (a field must be linear in the parameters)"
                .into());
        }
        if rhs.is_constant() {
            if rhs.affine.constant == 0.0 {
                return Err("division by zero".into());
            }
            return Ok(self.scale(1.0 / rhs.affine.constant));
        }
        Ok(self.times_node(&rhs.node(), true))
    }

    fn call(self, f: Func, name: &str) -> Result<Lin, String> {
        if self.has_params() {
            return Err(format!(
                "non-linear expression: function `{name}(...)` of a parameter (a field must be linear in the parameters; a function of the joints is fine)"
            ));
        }
        if self.is_constant() {
            return Ok(Lin::constant(f.apply(self.affine.constant)));
        }
        Ok(Lin {
            affine: Affine::constant(0.0),
            smooth: vec![(None, Node::Call(f, Arc::new(self.node())))],
            joints: BTreeMap::new(),
        })
    }
}

/// Parse a field expression: linear in the parameters, any smooth function of the
/// joints; `joint` names the joint symbols (their index), the rest are parameters.
pub fn parse_linear(src: &str, joint: &dyn Fn(&str) -> Option<usize>) -> Result<Lin, String> {
    if src.trim().is_empty() {
        return Err("empty expression".into());
    }
    // counted before tokenizing: a field of a million characters is refused at once
    if src.len() > 16 * MAX_TOKENS {
        return Err(format!(
            "{} characters long: a field may have at most {MAX_TOKENS} tokens (numbers, symbols, operators): simplify it",
            src.len()
        ));
    }
    let tokens = tokenize(src)?;
    if tokens.len() > MAX_TOKENS {
        return Err(format!(
            "{} tokens: a field may have at most {MAX_TOKENS} (numbers, symbols, operators): simplify it",
            tokens.len()
        ));
    }
    let mut p = Parser { tokens, pos: 0, depth: 0, joint };
    let out = p.expr()?;
    if p.pos < p.tokens.len() {
        return Err(format!("unexpected `{}` after the expression", describe(&p.tokens[p.pos])));
    }
    if !out.affine.constant.is_finite() || out.affine.terms.values().any(|v| !v.is_finite()) {
        return Err("expression is not finite".into());
    }
    Ok(out)
}

/// Parse a field expression into an affine combination of symbols (every symbol a
/// parameter: a product of two, or a function, is refused).
pub fn parse(src: &str) -> Result<Affine, String> {
    let out = parse_linear(src, &|_| None)?;
    if !out.smooth.is_empty() {
        return Err("non-linear expression (a field must be a linear combination of parameters and joints)".into());
    }
    Ok(out.affine)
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
    fn long_fields_are_refused_by_size_before_they_cost_anything() {
        // 200,000 factors overflowed the stack of the evaluation, 20,000 took minutes
        for n in [200_000, 20_000, 600] {
            let long = vec!["X"; n].join(" * ");
            let e = parse_linear(&long, &|s| (s == "X").then_some(0)).unwrap_err();
            assert!(e.contains("at most 512"), "{n} factors: {e}");
        }
        // the longest a field may be still parses and evaluates
        let most = vec!["X"; MAX_TOKENS / 2].join(" * ");
        let f = parse_linear(&most, &|s| (s == "X").then_some(0)).unwrap();
        assert_eq!(f.smooth.len(), 1);
        assert!((f.smooth[0].1.eval(&[1.0]) - 1.0).abs() < 1e-12);
        // as does a long sum of parameters times a joint function (nodes are shared)
        let sum = (0..60).map(|i| format!("p{i}")).collect::<Vec<_>>().join(" + ");
        let f = parse_linear(&format!("({sum}) * cos(X) * cos(X) * cos(X)"), &|s| (s == "X").then_some(0)).unwrap();
        assert_eq!(f.smooth.len(), 60);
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
        // within the size limit, the depth is what refuses
        let deep = format!("{}L1{}", "(".repeat(100), ")".repeat(100));
        assert!(parse(&deep).unwrap_err().contains("nested more than 64"));
        let signs = format!("{}L1", "-".repeat(100));
        assert!(parse(&signs).unwrap_err().contains("nested more than"));
        // far beyond it, the size refuses first
        let deep = format!("{}L1{}", "(".repeat(100_000), ")".repeat(100_000));
        assert!(parse(&deep).unwrap_err().contains("at most 512"));
        let ok = format!("{}L1{}", "(".repeat(20), ")".repeat(20));
        assert_eq!(parse(&ok).unwrap().terms.len(), 1);
    }
}
