//! Recursive-descent URScript parser: tokens → [`Stmt`]s. Nesting is bounded so hostile input
//! cannot overflow the stack.

use std::sync::Arc;

use super::ScriptError;
use super::ast::{BinOp, Expr, ExprKind, FuncDef, Stmt, StmtKind, Target, UnOp};
use super::lexer::{Tok, Token, tokenize};

/// Deepest accepted nesting of blocks plus expressions.
pub const MAX_NESTING: usize = 64;

/// Parse a whole program text.
pub fn parse_program(src: &str) -> Result<Vec<Stmt>, ScriptError> {
    let tokens = tokenize(src)?;
    let mut p = Parser {
        tokens,
        pos: 0,
        depth: 0,
    };
    let mut out = Vec::new();
    loop {
        p.skip_newlines();
        if p.at_end() {
            break;
        }
        if let Some(word) = p.peek_word()
            && matches!(word, "end" | "elif" | "else")
        {
            return Err(p.error(format!("`{word}` without a matching block")));
        }
        out.push(p.statement()?);
    }
    Ok(out)
}

struct Parser {
    tokens: Vec<Token>,
    pos: usize,
    depth: usize,
}

const KEYWORDS: [&str; 17] = [
    "def", "sec", "thread", "if", "elif", "else", "while", "end", "return", "global", "local",
    "and", "or", "not", "run", "join", "kill",
];

impl Parser {
    fn at_end(&self) -> bool {
        self.pos >= self.tokens.len()
    }

    fn line(&self) -> usize {
        self.tokens
            .get(self.pos)
            .or(self.tokens.last())
            .map_or(1, |t| t.line)
    }

    fn error(&self, msg: impl Into<String>) -> ScriptError {
        ScriptError::compile(self.line(), msg)
    }

    fn peek(&self) -> Option<&Tok> {
        self.tokens.get(self.pos).map(|t| &t.tok)
    }

    fn peek_at(&self, k: usize) -> Option<&Tok> {
        self.tokens.get(self.pos + k).map(|t| &t.tok)
    }

    fn peek_word(&self) -> Option<&str> {
        match self.peek() {
            Some(Tok::Ident(w)) => Some(w),
            _ => None,
        }
    }

    fn describe(&self) -> String {
        match self.peek() {
            None => "end of program".into(),
            Some(Tok::Newline) => "end of line".into(),
            Some(Tok::Int(v)) => format!("`{v}`"),
            Some(Tok::Float(v)) => format!("`{v}`"),
            Some(Tok::Str(s)) => format!("string \"{s}\""),
            Some(Tok::Ident(w)) => format!("`{w}`"),
            Some(Tok::PoseOpen) => "`p[`".into(),
            Some(Tok::Punct(p)) => format!("`{p}`"),
        }
    }

    fn eat_punct(&mut self, p: &str) -> bool {
        if matches!(self.peek(), Some(Tok::Punct(q)) if *q == p) {
            self.pos += 1;
            true
        } else {
            false
        }
    }

    fn expect_punct(&mut self, p: &str, what: &str) -> Result<(), ScriptError> {
        if self.eat_punct(p) {
            Ok(())
        } else {
            Err(self.error(format!("expected `{p}` {what}, found {}", self.describe())))
        }
    }

    fn eat_word(&mut self, w: &str) -> bool {
        if self.peek_word() == Some(w) {
            self.pos += 1;
            true
        } else {
            false
        }
    }

    fn name(&mut self, what: &str) -> Result<String, ScriptError> {
        match self.peek() {
            Some(Tok::Ident(w)) if !KEYWORDS.contains(&w.as_str()) => {
                let w = w.clone();
                self.pos += 1;
                Ok(w)
            }
            _ => Err(self.error(format!("expected {what}, found {}", self.describe()))),
        }
    }

    fn skip_newlines(&mut self) {
        while matches!(self.peek(), Some(Tok::Newline)) {
            self.pos += 1;
        }
    }

    fn end_of_statement(&mut self) -> Result<(), ScriptError> {
        match self.peek() {
            None => Ok(()),
            // a declaration may follow a statement on the same line, as the controller's
            // compiler allows (ur_rtde's header: `global a = # comment` / `0    global b = …`)
            Some(Tok::Ident(w)) if w == "global" || w == "local" => Ok(()),
            Some(Tok::Newline) => {
                self.pos += 1;
                Ok(())
            }
            _ => Err(self.error(format!("expected end of line, found {}", self.describe()))),
        }
    }

    fn enter(&mut self) -> Result<(), ScriptError> {
        self.depth += 1;
        if self.depth > MAX_NESTING {
            Err(self.error(format!("nesting deeper than {MAX_NESTING} levels")))
        } else {
            Ok(())
        }
    }

    /// Statements up to (not including) one of `stops`.
    fn block(
        &mut self,
        opener: &str,
        opener_line: usize,
        stops: &[&str],
    ) -> Result<Vec<Stmt>, ScriptError> {
        self.enter()?;
        let mut out = Vec::new();
        loop {
            self.skip_newlines();
            match self.peek_word() {
                Some(w) if stops.contains(&w) => break,
                _ => {}
            }
            if self.at_end() {
                return Err(ScriptError::compile(
                    opener_line,
                    format!("`{opener}` block opened here has no matching `end`"),
                ));
            }
            out.push(self.statement()?);
        }
        self.depth -= 1;
        Ok(out)
    }

    fn statement(&mut self) -> Result<Stmt, ScriptError> {
        let line = self.line();
        let kind = match self.peek_word() {
            Some("def") | Some("sec") | Some("thread") => {
                let word = self.peek_word().unwrap_or_default().to_string();
                self.pos += 1;
                let name = self.name("a function name")?;
                self.expect_punct("(", "after the function name")?;
                let mut params = Vec::new();
                if !self.eat_punct(")") {
                    loop {
                        let p = self.name("a parameter name")?;
                        let default = if self.eat_punct("=") {
                            Some(self.expr()?)
                        } else {
                            None
                        };
                        params.push((p, default));
                        if self.eat_punct(")") {
                            break;
                        }
                        self.expect_punct(",", "between parameters")?;
                    }
                }
                self.expect_punct(":", &format!("after `{word} {name}(…)`"))?;
                let body = self.block(&word, line, &["end"])?;
                self.eat_word("end");
                let def = Arc::new(FuncDef {
                    name,
                    params,
                    body,
                    line,
                    secondary: word == "sec",
                });
                if word == "thread" {
                    StmtKind::Thread(def)
                } else {
                    StmtKind::Def(def)
                }
            }
            Some("if") => {
                self.pos += 1;
                let mut branches = Vec::new();
                let cond = self.expr()?;
                self.expect_punct(":", "after the `if` condition")?;
                let body = self.block("if", line, &["elif", "else", "end"])?;
                branches.push((cond, body));
                let mut otherwise = Vec::new();
                loop {
                    if self.eat_word("elif") {
                        let l = self.line();
                        let cond = self.expr()?;
                        self.expect_punct(":", "after the `elif` condition")?;
                        let body = self.block("elif", l, &["elif", "else", "end"])?;
                        branches.push((cond, body));
                    } else if self.eat_word("else") {
                        let l = self.line();
                        self.expect_punct(":", "after `else`")?;
                        otherwise = self.block("else", l, &["end"])?;
                        self.eat_word("end");
                        break;
                    } else {
                        self.eat_word("end");
                        break;
                    }
                }
                StmtKind::If {
                    branches,
                    otherwise,
                }
            }
            Some("while") => {
                self.pos += 1;
                let cond = self.expr()?;
                self.expect_punct(":", "after the `while` condition")?;
                let body = self.block("while", line, &["end"])?;
                self.eat_word("end");
                StmtKind::While { cond, body }
            }
            Some("return") => {
                self.pos += 1;
                if matches!(self.peek(), Some(Tok::Newline) | None) {
                    StmtKind::Return(None)
                } else {
                    StmtKind::Return(Some(self.expr()?))
                }
            }
            Some("break") => {
                self.pos += 1;
                StmtKind::Break
            }
            Some("continue") => {
                self.pos += 1;
                StmtKind::Continue
            }
            Some("halt") => {
                self.pos += 1;
                StmtKind::Halt
            }
            Some("join") => {
                self.pos += 1;
                StmtKind::Join(self.name("a thread handle")?)
            }
            Some("kill") => {
                self.pos += 1;
                StmtKind::Kill(self.name("a thread handle")?)
            }
            Some("global") | Some("local") => {
                let global = self.peek_word() == Some("global");
                self.pos += 1;
                let name = self.name("a variable name")?;
                self.expect_punct(
                    "=",
                    &format!("after `{} {name}`", if global { "global" } else { "local" }),
                )?;
                // the value may start on the next line (ur_rtde's script header relies on it)
                self.skip_newlines();
                if self.eat_word("run") {
                    let thread = self.name("a thread name")?;
                    self.expect_punct("(", "after the thread name")?;
                    self.expect_punct(")", "(threads take no arguments)")?;
                    StmtKind::Run {
                        handle: name,
                        thread,
                        scope: Some(global),
                    }
                } else {
                    let value = self.expr()?;
                    StmtKind::Assign {
                        target: Target::Name(name),
                        value,
                        scope: Some(global),
                    }
                }
            }
            Some("end") | Some("elif") | Some("else") => {
                return Err(self.error(format!(
                    "unexpected `{}`",
                    self.peek_word().unwrap_or_default()
                )));
            }
            _ => self.simple_statement()?,
        };
        self.end_of_statement()?;
        Ok(Stmt { kind, line })
    }

    fn simple_statement(&mut self) -> Result<StmtKind, ScriptError> {
        // `x = …`, `x[i] = …`, `h = run t()`, or an expression
        if matches!(self.peek(), Some(Tok::PoseOpen)) {
            // `p[i] = v`: an element of a variable named `p` (the tokenizer saw a pose opener)
            let save = self.pos;
            self.pos += 1;
            let index = self.expr()?;
            if self.eat_punct("]") && self.eat_punct("=") {
                let value = self.expr()?;
                return Ok(StmtKind::Assign {
                    target: Target::Index("p".into(), index),
                    value,
                    scope: None,
                });
            }
            self.pos = save;
        }
        if let Some(Tok::Ident(name)) = self.peek()
            && !KEYWORDS.contains(&name.as_str())
        {
            let name = name.clone();
            if matches!(self.peek_at(1), Some(Tok::Punct("="))) {
                self.pos += 2;
                if self.eat_word("run") {
                    let thread = self.name("a thread name")?;
                    self.expect_punct("(", "after the thread name")?;
                    self.expect_punct(")", "(threads take no arguments)")?;
                    return Ok(StmtKind::Run {
                        handle: name,
                        thread,
                        scope: None,
                    });
                }
                let value = self.expr()?;
                return Ok(StmtKind::Assign {
                    target: Target::Name(name),
                    value,
                    scope: None,
                });
            }
            if matches!(self.peek_at(1), Some(Tok::Punct("["))) {
                // could be `x[i] = v` or an expression statement starting with `x[i]`
                let save = self.pos;
                self.pos += 2;
                let index = self.expr()?;
                if self.eat_punct("]") && self.eat_punct("=") {
                    let value = self.expr()?;
                    return Ok(StmtKind::Assign {
                        target: Target::Index(name, index),
                        value,
                        scope: None,
                    });
                }
                self.pos = save;
            }
        }
        Ok(StmtKind::Expr(self.expr()?))
    }

    fn expr(&mut self) -> Result<Expr, ScriptError> {
        self.enter()?;
        let e = self.or_expr();
        self.depth -= 1;
        e
    }

    fn or_expr(&mut self) -> Result<Expr, ScriptError> {
        let mut left = self.and_expr()?;
        while self.peek_word() == Some("or") {
            let line = self.line();
            self.pos += 1;
            let right = self.and_expr()?;
            left = Expr {
                kind: ExprKind::Binary(BinOp::Or, Box::new(left), Box::new(right)),
                line,
            };
        }
        Ok(left)
    }

    fn and_expr(&mut self) -> Result<Expr, ScriptError> {
        let mut left = self.not_expr()?;
        while self.peek_word() == Some("and") {
            let line = self.line();
            self.pos += 1;
            let right = self.not_expr()?;
            left = Expr {
                kind: ExprKind::Binary(BinOp::And, Box::new(left), Box::new(right)),
                line,
            };
        }
        Ok(left)
    }

    fn not_expr(&mut self) -> Result<Expr, ScriptError> {
        if self.peek_word() == Some("not") {
            let line = self.line();
            self.pos += 1;
            self.enter()?;
            let inner = self.not_expr()?;
            self.depth -= 1;
            return Ok(Expr {
                kind: ExprKind::Unary(UnOp::Not, Box::new(inner)),
                line,
            });
        }
        self.comparison()
    }

    fn comparison(&mut self) -> Result<Expr, ScriptError> {
        let mut left = self.additive()?;
        loop {
            let op = match self.peek() {
                Some(Tok::Punct("==")) => BinOp::Eq,
                Some(Tok::Punct("!=")) => BinOp::Ne,
                Some(Tok::Punct("<")) => BinOp::Lt,
                Some(Tok::Punct("<=")) => BinOp::Le,
                Some(Tok::Punct(">")) => BinOp::Gt,
                Some(Tok::Punct(">=")) => BinOp::Ge,
                _ => return Ok(left),
            };
            let line = self.line();
            self.pos += 1;
            let right = self.additive()?;
            left = Expr {
                kind: ExprKind::Binary(op, Box::new(left), Box::new(right)),
                line,
            };
        }
    }

    fn additive(&mut self) -> Result<Expr, ScriptError> {
        let mut left = self.term()?;
        loop {
            let op = match self.peek() {
                Some(Tok::Punct("+")) => BinOp::Add,
                Some(Tok::Punct("-")) => BinOp::Sub,
                _ => return Ok(left),
            };
            let line = self.line();
            self.pos += 1;
            let right = self.term()?;
            left = Expr {
                kind: ExprKind::Binary(op, Box::new(left), Box::new(right)),
                line,
            };
        }
    }

    fn term(&mut self) -> Result<Expr, ScriptError> {
        let mut left = self.unary()?;
        loop {
            let op = match self.peek() {
                Some(Tok::Punct("*")) => BinOp::Mul,
                Some(Tok::Punct("/")) => BinOp::Div,
                Some(Tok::Punct("%")) => BinOp::Rem,
                _ => return Ok(left),
            };
            let line = self.line();
            self.pos += 1;
            let right = self.unary()?;
            left = Expr {
                kind: ExprKind::Binary(op, Box::new(left), Box::new(right)),
                line,
            };
        }
    }

    fn unary(&mut self) -> Result<Expr, ScriptError> {
        let line = self.line();
        if self.eat_punct("-") {
            self.enter()?;
            let inner = self.unary()?;
            self.depth -= 1;
            // fold literals so `-1` stays a literal
            return Ok(match inner.kind {
                ExprKind::Int(v) => Expr {
                    kind: ExprKind::Int(v.wrapping_neg()),
                    line,
                },
                ExprKind::Float(v) => Expr {
                    kind: ExprKind::Float(-v),
                    line,
                },
                _ => Expr {
                    kind: ExprKind::Unary(UnOp::Neg, Box::new(inner)),
                    line,
                },
            });
        }
        if self.eat_punct("+") {
            self.enter()?;
            let inner = self.unary();
            self.depth -= 1;
            return inner;
        }
        self.postfix()
    }

    fn postfix(&mut self) -> Result<Expr, ScriptError> {
        let mut e = self.atom()?;
        loop {
            let line = self.line();
            if self.eat_punct("[") {
                let index = self.expr()?;
                self.expect_punct("]", "after an index")?;
                e = Expr {
                    kind: ExprKind::Index {
                        base: Box::new(e),
                        index: Box::new(index),
                    },
                    line,
                };
            } else if self.eat_punct(".") {
                let field = self.name("a field name after `.`")?;
                e = Expr {
                    kind: ExprKind::Field {
                        base: Box::new(e),
                        field,
                    },
                    line,
                };
            } else {
                return Ok(e);
            }
        }
    }

    fn list_items(&mut self, close: &str) -> Result<Vec<Expr>, ScriptError> {
        let mut items = Vec::new();
        if self.eat_punct(close) {
            return Ok(items);
        }
        loop {
            items.push(self.expr()?);
            if self.eat_punct(close) {
                return Ok(items);
            }
            self.expect_punct(",", "between list items")?;
        }
    }

    fn atom(&mut self) -> Result<Expr, ScriptError> {
        let line = self.line();
        let Some(tok) = self.peek().cloned() else {
            return Err(self.error("expected an expression, found end of program"));
        };
        let kind = match tok {
            Tok::Int(v) => {
                self.pos += 1;
                ExprKind::Int(v)
            }
            Tok::Float(v) => {
                self.pos += 1;
                ExprKind::Float(v)
            }
            Tok::Str(s) => {
                self.pos += 1;
                ExprKind::Str(s.into())
            }
            Tok::PoseOpen => {
                self.pos += 1;
                let mut items = self.list_items("]")?;
                if items.len() == 1 {
                    // `p[i]`: an index into a variable named `p` (ur_rtde's `scale_pose(p, …)`)
                    let index = items.remove(0);
                    return Ok(Expr {
                        kind: ExprKind::Index {
                            base: Box::new(Expr {
                                kind: ExprKind::Name("p".into()),
                                line,
                            }),
                            index: Box::new(index),
                        },
                        line,
                    });
                }
                if items.len() != 6 {
                    return Err(ScriptError::compile(
                        line,
                        format!("a pose `p[…]` needs 6 values, found {}", items.len()),
                    ));
                }
                ExprKind::Pose(items)
            }
            Tok::Punct("[") => {
                self.pos += 1;
                ExprKind::List(self.list_items("]")?)
            }
            Tok::Punct("(") => {
                self.pos += 1;
                let e = self.expr()?;
                self.expect_punct(")", "to close `(`")?;
                return Ok(e);
            }
            Tok::Ident(w) if w == "True" || w == "true" => {
                self.pos += 1;
                ExprKind::Bool(true)
            }
            Tok::Ident(w) if w == "False" || w == "false" => {
                self.pos += 1;
                ExprKind::Bool(false)
            }
            Tok::Ident(w) if !KEYWORDS.contains(&w.as_str()) => {
                self.pos += 1;
                if self.eat_punct("(") {
                    let mut args = Vec::new();
                    let mut named = Vec::new();
                    if !self.eat_punct(")") {
                        loop {
                            if let (Some(Tok::Ident(n)), Some(Tok::Punct("="))) =
                                (self.peek(), self.peek_at(1))
                            {
                                let n = n.clone();
                                self.pos += 2;
                                named.push((n, self.expr()?));
                            } else {
                                if !named.is_empty() {
                                    return Err(
                                        self.error("a positional argument after a named one")
                                    );
                                }
                                args.push(self.expr()?);
                            }
                            if self.eat_punct(")") {
                                break;
                            }
                            self.expect_punct(",", "between arguments")?;
                        }
                    }
                    ExprKind::Call {
                        name: w,
                        args,
                        named,
                    }
                } else {
                    ExprKind::Name(w)
                }
            }
            _ => {
                return Err(
                    self.error(format!("expected an expression, found {}", self.describe()))
                );
            }
        };
        Ok(Expr { kind, line })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_blocks_and_precedence() {
        let prog = parse_program(
            "def f(a, b=2):\n  if a > 1 and not b == 3:\n    return a + b * 2\n  elif a == 0:\n    return -1\n  else:\n    return 0\n  end\nend\n",
        )
        .unwrap();
        assert_eq!(prog.len(), 1);
        let StmtKind::Def(def) = &prog[0].kind else {
            panic!("not a def")
        };
        assert_eq!(def.params.len(), 2);
        let StmtKind::If {
            branches,
            otherwise,
        } = &def.body[0].kind
        else {
            panic!("not an if")
        };
        assert_eq!(branches.len(), 2);
        assert_eq!(otherwise.len(), 1);
        let StmtKind::Return(Some(e)) = &branches[0].1[0].kind else {
            panic!("not a return")
        };
        // a + (b * 2)
        let ExprKind::Binary(BinOp::Add, _, r) = &e.kind else {
            panic!("not +")
        };
        assert!(matches!(r.kind, ExprKind::Binary(BinOp::Mul, _, _)));
    }

    #[test]
    fn parses_the_constructs_of_ur_rtde_s_control_script() {
        // a declaration's value on the next line after a comment, a declaration after a
        // statement on one line, `global h = run t()`, a parameter named `p` indexed, an
        // empty `elif` body
        let prog = parse_program(
            "def c():\n    global a = # float offset\n0    global b = # int offset\n0    global x = 2\n  \
             thread t():\n    sync()\n  end\n  def s(p, f):\n    p[0] = p[0] * f\n    return p\n  end\n  \
             global h = run t()\n  if a == 1:\n    kill h\n  elif a == 255:\n  end\nend\n",
        )
        .unwrap();
        let StmtKind::Def(def) = &prog[0].kind else {
            panic!("not a def")
        };
        let decls: Vec<_> = def.body[..3]
            .iter()
            .map(|s| match &s.kind {
                StmtKind::Assign {
                    target: Target::Name(n),
                    value,
                    scope: Some(true),
                } => (n.clone(), value.kind.clone(), s.line),
                other => panic!("not a global declaration: {other:?}"),
            })
            .collect();
        assert_eq!(
            decls,
            vec![
                ("a".into(), ExprKind::Int(0), 2),
                ("b".into(), ExprKind::Int(0), 3),
                ("x".into(), ExprKind::Int(2), 4),
            ]
        );
        assert!(matches!(
            &def.body[5].kind,
            StmtKind::Run { handle, thread, scope: Some(true) } if handle == "h" && thread == "t"
        ));
        let StmtKind::Def(s) = &def.body[4].kind else {
            panic!("not the def of s")
        };
        assert!(matches!(
            &s.body[0].kind,
            StmtKind::Assign { target: Target::Index(n, _), .. } if n == "p"
        ));
        // a pose literal still needs 6 values
        assert!(parse_program("x = p[1, 2]\n").is_err());
    }

    #[test]
    fn compile_errors_name_line_and_construct() {
        let check = |src: &str, line: usize, needle: &str| {
            let e = parse_program(src).unwrap_err();
            assert_eq!(e.line, line, "{src:?}: {e}");
            assert!(e.to_string().contains(needle), "{src:?}: {e}");
        };
        check("def f():\n  x = 1\n", 1, "no matching `end`");
        check("x = 1\nif x\n  y = 2\nend\n", 2, "`:`");
        check("end\n", 1, "`end`");
        check("x = p[1, 2]\n", 1, "6 values");
        check("movej([1,2,3,4,5,6] a=1)\n", 1, "`,`");
        check(
            &format!("x = {}1{}\n", "(".repeat(200), ")".repeat(200)),
            1,
            "nesting",
        );
    }
}
